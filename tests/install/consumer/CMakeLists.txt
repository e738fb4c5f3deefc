# An out-of-tree project that uses an installed occwm through find_package (the way an embedder
# would): the C embedding example and a small C++ program against the shared library, the C++
# one again against the static archive, and one translation unit per installed header (each must
# compile on its own with nothing but the installed prefix: no Eigen, no FlatBuffers).
cmake_minimum_required(VERSION 3.25)
project(occwm_consumer C CXX)

find_package(occwm 0.1 CONFIG REQUIRED COMPONENTS static)
message(STATUS "occwm ${occwm_VERSION} from ${occwm_DIR}")
if(NOT DEFINED OCCWM_EXAMPLE_C)
  message(FATAL_ERROR "pass -DOCCWM_EXAMPLE_C=<the C embedding example's main.c>")
endif()

add_executable(consumer_c ${OCCWM_EXAMPLE_C})
target_link_libraries(consumer_c PRIVATE occwm::runtime)
target_compile_options(consumer_c PRIVATE -Wall -Wextra -Werror)

add_executable(consumer_cpp consumer.cpp)
target_link_libraries(consumer_cpp PRIVATE occwm::runtime)
target_compile_options(consumer_cpp PRIVATE -Wall -Wextra -Werror)

add_executable(consumer_cpp_static consumer.cpp)
target_link_libraries(consumer_cpp_static PRIVATE occwm::runtime_static)

# Self-containment of the installed headers (geometry_eigen.h is the optional Eigen adapter).
get_target_property(_inc occwm::runtime INTERFACE_INCLUDE_DIRECTORIES)
file(GLOB _headers ${_inc}/occwm/*.h)
set(_tus)
foreach(h IN LISTS _headers)
  get_filename_component(_name ${h} NAME_WE)
  if(_name STREQUAL "geometry_eigen")
    continue()
  endif()
  set(_tu ${CMAKE_CURRENT_BINARY_DIR}/header_${_name}.cpp)
  file(WRITE ${_tu} "#include \"occwm/${_name}.h\"\n")
  list(APPEND _tus ${_tu})
endforeach()
list(LENGTH _tus _n)
if(_n LESS 10)
  message(FATAL_ERROR "only ${_n} installed headers found under ${_inc}/occwm")
endif()
add_library(consumer_headers OBJECT ${_tus})
target_link_libraries(consumer_headers PRIVATE occwm::runtime)
# The C headers compile as C too.
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/c_headers.c
  "#include \"occwm/occwm.h\"\n#include \"occwm/occwm_sequence.h\"\nint occwm_consumer_c_headers;\n")
add_library(consumer_c_headers OBJECT ${CMAKE_CURRENT_BINARY_DIR}/c_headers.c)
target_link_libraries(consumer_c_headers PRIVATE occwm::runtime)
set_target_properties(consumer_c_headers PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
