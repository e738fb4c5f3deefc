# The installed package: `cmake --install` into a temporary prefix, then out-of-tree consumers
# built against it through find_package(occwm) and pkg-config (run_install_test.sh).
if(TARGET occwm_runtime_shared)
  add_test(NAME install_consumer
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_install_test.sh ${PROJECT_BINARY_DIR}
      ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/models/roboocc-geo-small.occwm ${OCCWM_APPS_SEQ}
      ${CMAKE_CURRENT_BINARY_DIR}/work)
  set_tests_properties(install_consumer PROPERTIES FIXTURES_REQUIRED occwm_apps_data
    LABELS install TIMEOUT 600
    PASS_REGULAR_EXPRESSION "find_package and pkg-config consumers ran")
endif()
