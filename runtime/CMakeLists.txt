# The runtime is compiled once (position-independent objects) and linked twice: the static
# library the in-tree tools use (occwm_runtime, alias occwm::runtime) and the shared library an
# embedder gets from the installed package (occwm_runtime_shared). runtime/install.cmake exports
# both: occwm::runtime (shared) and occwm::runtime_static.
# runtime/src is one folder per layer (docs/runtime.md "Map"): format/ (the model, sequence and
# snapshot files, their codec), engine/ (prepare, plan, sessions, executors), kernels/, capi/
# (the C firewall), support/ (geometry checks, file helpers and metrics the tools share).
add_library(occwm_runtime_objects OBJECT
  src/support/file_io.cpp
  src/support/geometry.cpp
  src/support/metrics.cpp
  src/capi/occwm.cpp
  src/capi/occwm_sequence.cpp)
# Components add their sources: the file formats (format.cmake) and the inference engine with
# its kernels (engine.cmake).
include(${CMAKE_CURRENT_SOURCE_DIR}/format.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/engine.cmake OPTIONAL)
set_target_properties(occwm_runtime_objects PROPERTIES POSITION_INDEPENDENT_CODE ON)
# occwm_version() reports the project version (the package's and the soname's).
target_compile_definitions(occwm_runtime_objects PRIVATE OCCWM_VERSION_STRING="${PROJECT_VERSION}")
add_dependencies(occwm_runtime_objects occwm_schemas)
# include/ is the embedding API (installed); internal/ holds the in-tree headers the tools and
# tests share with the runtime (the block IR, the model-file loader, file and metric helpers),
# never installed.
target_include_directories(occwm_runtime_objects
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
         $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/internal>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${OCCWM_GENERATED_DIR}/occwm/fbs)
# Eigen is an implementation detail: no installed header but the optional geometry_eigen.h
# includes it.
target_link_libraries(occwm_runtime_objects
  PRIVATE occwm_project_options Eigen3::Eigen flatbuffers::flatbuffers PkgConfig::ZSTD
          OpenMP::OpenMP_CXX spdlog::spdlog Threads::Threads ZLIB::ZLIB)

# What linking the runtime's objects needs.
set(OCCWM_RUNTIME_LINK_DEPS flatbuffers::flatbuffers PkgConfig::ZSTD OpenMP::OpenMP_CXX
  spdlog::spdlog Threads::Threads ZLIB::ZLIB)

function(occwm_runtime_library target kind)
  add_library(${target} ${kind} $<TARGET_OBJECTS:occwm_runtime_objects>)
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/internal> $<INSTALL_INTERFACE:include>)
  # The C++ headers use std::span; the C headers need only C99.
  target_compile_features(${target} PUBLIC cxx_std_20)
  set_target_properties(${target} PROPERTIES OUTPUT_NAME occwm)
endfunction()

occwm_runtime_library(occwm_runtime STATIC)
add_library(occwm::runtime ALIAS occwm_runtime)
# In-tree code (tools, tests) does pose arithmetic through occwm/geometry_eigen.h.
target_link_libraries(occwm_runtime
  PUBLIC $<BUILD_INTERFACE:Eigen3::Eigen>
  PRIVATE ${OCCWM_RUNTIME_LINK_DEPS})
set_target_properties(occwm_runtime PROPERTIES EXPORT_NAME runtime_static)

option(OCCWM_BUILD_SHARED "Build the shared runtime library (installed as occwm::runtime)" ON)
if(OCCWM_BUILD_SHARED)
  occwm_runtime_library(occwm_runtime_shared SHARED)
  target_link_libraries(occwm_runtime_shared PRIVATE ${OCCWM_RUNTIME_LINK_DEPS})
  # 0.x: every minor version may break the ABI, so the soname carries major.minor.
  set_target_properties(occwm_runtime_shared PROPERTIES
    EXPORT_NAME runtime
    VERSION ${PROJECT_VERSION}
    SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
endif()

include(${CMAKE_CURRENT_SOURCE_DIR}/install.cmake)
