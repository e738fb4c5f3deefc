include(GoogleTest)
# OCCWM_GTEST_COST_<name>: seconds, so that ctest starts the long tests first (see
# tests/python/CMakeLists.txt).
function(occwm_gtest name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE occwm_project_options GTest::gtest GTest::gtest_main)
  set(_cost 0)
  if(DEFINED OCCWM_GTEST_COST_${name})
    set(_cost ${OCCWM_GTEST_COST_${name}})
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS cpp COST ${_cost})
endfunction()
# 32 s with the AVX-512 kernels, 136 s with AVX2 only; 8 and 7 s.
set(OCCWM_GTEST_COST_test_soak 100)
set(OCCWM_GTEST_COST_test_concurrency 8)

occwm_gtest(test_sequence test_sequence.cpp)
target_link_libraries(test_sequence PRIVATE occwm::runtime)
occwm_gtest(test_metrics test_metrics.cpp)
target_link_libraries(test_metrics PRIVATE occwm::runtime)

# Each component keeps its own test list.
include(${CMAKE_CURRENT_SOURCE_DIR}/synth.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/render_eval.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/model_file.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/runtime.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/apps.cmake OPTIONAL)
