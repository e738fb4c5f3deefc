# Tests of the application layer: the benchmark harness (tools/bench).
occwm_gtest(test_bench_tools test_bench_tools.cpp)
target_link_libraries(test_bench_tools PRIVATE occwm::bench)
