# The benchmark harness behind `occwm bench` (docs/benchmarks.md): repetition timing, machine
# and build facts, the PyTorch reference's side run as a child process, the report, and the
# orchestration of a run (plan.h, scene.h, checks.h, harness.h).
add_library(occwm_bench
  timing.cpp
  system_info.cpp
  child_process.cpp
  pytorch_runner.cpp
  onnxruntime_runner.cpp
  runtime_bench.cpp
  report.cpp
  scene.cpp
  checks.cpp
  harness.cpp)
add_library(occwm::bench ALIAS occwm_bench)
target_include_directories(occwm_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(occwm_bench PRIVATE
  OCCWM_BUILD_TYPE="${CMAKE_BUILD_TYPE}" OCCWM_VERSION="${PROJECT_VERSION}")
target_link_libraries(occwm_bench
  PUBLIC occwm::runtime nlohmann_json::nlohmann_json
  PRIVATE occwm_project_options occwm::synth fmt::fmt spdlog::spdlog)
