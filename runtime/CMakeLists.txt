add_library(occwm_runtime
  src/file_io.cpp
  src/geometry.cpp
  src/metrics.cpp
  src/sequence_io.cpp
  src/sequence_c_api.cpp
  src/zstd_codec.cpp)
add_library(occwm::runtime ALIAS occwm_runtime)
# Components add their sources: the model file loader (format.cmake) and the inference engine
# (engine.cmake).
include(${CMAKE_CURRENT_SOURCE_DIR}/format.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/engine.cmake OPTIONAL)
add_dependencies(occwm_runtime occwm_schemas)
target_include_directories(occwm_runtime
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${OCCWM_GENERATED_DIR}/occwm/fbs)
target_link_libraries(occwm_runtime
  PUBLIC Eigen3::Eigen
  PRIVATE occwm_project_options flatbuffers::flatbuffers PkgConfig::ZSTD)
