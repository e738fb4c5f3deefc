include(GoogleTest)
function(occwm_gtest name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE occwm_project_options GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS cpp)
endfunction()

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
