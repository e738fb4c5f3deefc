add_executable(bench_io bench_io.cpp)
target_link_libraries(bench_io PRIVATE occwm_project_options occwm::runtime benchmark::benchmark)
# Inference engine kernels and steps (issue 5); the step cases need the tests' golden models.
add_executable(bench_kernels bench_kernels.cpp)
target_include_directories(bench_kernels PRIVATE ${CMAKE_SOURCE_DIR}/runtime/src)
target_link_libraries(bench_kernels PRIVATE occwm_project_options occwm::runtime
  benchmark::benchmark OpenMP::OpenMP_CXX occwm_kernel_reference
  $<TARGET_NAME_IF_EXISTS:occwm_runtime_testlib>)
