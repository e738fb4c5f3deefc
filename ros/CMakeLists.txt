# The ROS 1 node (occwm_ros) and its messages (occwm_msgs, C++ and Python), built when Debian's
# ROS 1 development packages are found (OCCWM_BUILD_ROS=AUTO), skipped otherwise. The
# scene-to-rosbag writer is ros/scripts/occwm_rosbag.py (Python rosbag). docs/on-a-robot.md.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OCCWM_ROS QUIET IMPORTED_TARGET roscpp roscpp_serialization rostime tf2_ros)
find_program(OCCWM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
set(OCCWM_GENCPP /usr/lib/gencpp/gen_cpp.py)
set(OCCWM_GENPY_MSG /usr/lib/genpy/genmsg_py.py)
set(OCCWM_GENPY_SRV /usr/lib/genpy/gensrv_py.py)
set(OCCWM_STD_MSGS /usr/share/std_msgs/msg)
set(_missing "")
if(NOT OCCWM_ROS_FOUND)
  list(APPEND _missing "roscpp/tf2_ros (libroscpp-dev libtf2-ros-dev)")
endif()
if(NOT EXISTS ${OCCWM_GENCPP} OR NOT EXISTS ${OCCWM_GENPY_MSG} OR
   NOT EXISTS ${OCCWM_STD_MSGS}/Header.msg)
  list(APPEND _missing "gencpp, genpy and the std_msgs definitions (python3-gencpp python3-genpy ros-std-msgs)")
endif()
if(_missing)
  if(OCCWM_BUILD_ROS STREQUAL "ON")
    message(FATAL_ERROR "OCCWM_BUILD_ROS=ON but missing: ${_missing}")
  endif()
  message(STATUS "occwm: the ROS node is not built (missing: ${_missing})")
  return()
endif()
message(STATUS "occwm: building the ROS 1 node occwm_ros")

# occwm_msgs: C++ headers generated from ros/msg and ros/srv by Debian's gencpp.
set(_gen ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(_headers "")
foreach(def msg/FramePose.msg msg/OccupancyFrame.msg msg/PoseSequence.msg srv/Forecast.srv)
  get_filename_component(_name ${def} NAME_WE)
  set(_out ${_gen}/occwm_msgs/${_name}.h)
  add_custom_command(
    OUTPUT ${_out}
    COMMAND ${OCCWM_PYTHON3} ${OCCWM_GENCPP} -p occwm_msgs
            -Ioccwm_msgs:${CMAKE_CURRENT_SOURCE_DIR}/msg -Istd_msgs:${OCCWM_STD_MSGS}
            -o ${_gen}/occwm_msgs -e /usr/share/gencpp ${CMAKE_CURRENT_SOURCE_DIR}/${def}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${def} ${CMAKE_CURRENT_SOURCE_DIR}/msg/FramePose.msg
            ${CMAKE_CURRENT_SOURCE_DIR}/msg/OccupancyFrame.msg
    COMMENT "gencpp ${def}")
  list(APPEND _headers ${_out})
endforeach()
# and Python modules (genpy) under generated/python, for the bag writer and the tests.
set(_py ${_gen}/python/occwm_msgs)
set(_msgs ${CMAKE_CURRENT_SOURCE_DIR}/msg/FramePose.msg ${CMAKE_CURRENT_SOURCE_DIR}/msg/OccupancyFrame.msg
  ${CMAKE_CURRENT_SOURCE_DIR}/msg/PoseSequence.msg)
set(_inc -Ioccwm_msgs:${CMAKE_CURRENT_SOURCE_DIR}/msg -Istd_msgs:${OCCWM_STD_MSGS})
add_custom_command(
  OUTPUT ${_py}/__init__.py ${_py}/msg/__init__.py ${_py}/srv/__init__.py
  COMMAND ${OCCWM_PYTHON3} ${OCCWM_GENPY_MSG} -p occwm_msgs ${_inc} -o ${_py}/msg ${_msgs}
  COMMAND ${OCCWM_PYTHON3} ${OCCWM_GENPY_MSG} --initpy -p occwm_msgs -o ${_py}/msg
  COMMAND ${OCCWM_PYTHON3} ${OCCWM_GENPY_SRV} -p occwm_msgs ${_inc} -o ${_py}/srv
          ${CMAKE_CURRENT_SOURCE_DIR}/srv/Forecast.srv
  COMMAND ${OCCWM_PYTHON3} ${OCCWM_GENPY_SRV} --initpy -p occwm_msgs -o ${_py}/srv
  COMMAND ${CMAKE_COMMAND} -E touch ${_py}/__init__.py
  DEPENDS ${_msgs} ${CMAKE_CURRENT_SOURCE_DIR}/srv/Forecast.srv
  COMMENT "genpy occwm_msgs")
add_custom_target(occwm_msgs_generate ALL DEPENDS ${_headers} ${_py}/__init__.py)
set(OCCWM_ROS_PYTHON ${_gen}/python PARENT_SCOPE)
add_library(occwm_msgs INTERFACE)
add_dependencies(occwm_msgs occwm_msgs_generate)
# The ROS headers are third-party code: included as system headers (no project warnings).
target_include_directories(occwm_msgs SYSTEM INTERFACE ${_gen})
target_link_libraries(occwm_msgs INTERFACE PkgConfig::OCCWM_ROS)

# The runtime behind a C++17 interface (engine.h): ROS 1's message headers need C++17 or older
# (std::allocator<void>::rebind), the runtime's C++ API C++20. Only engine.cpp is C++20; the
# runtime is linked privately so that its C++20 requirement does not reach the ROS code.
add_library(occwm_ros_engine STATIC src/engine.cpp)
target_include_directories(occwm_ros_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(occwm_ros_engine PRIVATE occwm::runtime occwm_project_options)

# The node's pieces (conversions, latency statistics, the node) as one library the tests link.
add_library(occwm_ros_lib STATIC src/convert.cpp src/latency.cpp src/node.cpp)
target_include_directories(occwm_ros_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(occwm_ros_lib PUBLIC occwm_msgs occwm_ros_engine PRIVATE occwm_project_options)

add_executable(occwm_ros src/main.cpp)
target_link_libraries(occwm_ros PRIVATE occwm_ros_lib occwm_project_options)
set_target_properties(occwm_ros_lib occwm_ros PROPERTIES CXX_STANDARD 17)
# The build folder as a ROS package (occwm_ros) for roslaunch: ros/launch/occwm.launch.
configure_file(package.xml.in ${CMAKE_CURRENT_BINARY_DIR}/package.xml @ONLY)

install(TARGETS occwm_ros RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(OCCWM_BUILD_TESTS)
  add_subdirectory(test)
endif()
