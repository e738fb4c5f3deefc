add_executable(bench_io bench_io.cpp)
target_link_libraries(bench_io PRIVATE occwm_project_options occwm::runtime benchmark::benchmark)
