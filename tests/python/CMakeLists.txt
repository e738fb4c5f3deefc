# The pytest suite runs under Debian's interpreter (the one with python3-torch), with the
# freshly built CLI on hand for the cross-language checks.
add_test(NAME pytest
  COMMAND ${OCCWM_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/tests/python
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(pytest PROPERTIES
  LABELS python
  TIMEOUT 900
  ENVIRONMENT "PYTHONPATH=${CMAKE_SOURCE_DIR}/tools/python;OCCWM_BIN=$<TARGET_FILE:occwm>;OCCWM_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
