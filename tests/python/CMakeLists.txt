# The pytest suite runs under Debian's interpreter (the one with python3-torch), with the
# freshly built CLI on hand for the cross-language checks. One ctest entry per test file, so
# ctest runs them in parallel and a failure names its file.
# The runtime's Python binding, when it is built: tests that use it then must find it (they skip
# only when OCCWM_RUNTIME_PYTHON is unset).
set(_binding_env "")
if(TARGET occwm_runtime_python)
  set(_binding_env ";OCCWM_RUNTIME_PYTHON=${OCCWM_PYTHON_MODULE_DIR}")
endif()
file(GLOB _pytest_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.py)
foreach(_file ${_pytest_files})
  get_filename_component(_name ${_file} NAME_WE)
  add_test(NAME pytest_${_name}
    COMMAND ${OCCWM_PYTHON} -m pytest -q -p no:cacheprovider ${_file}
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(pytest_${_name} PROPERTIES
    LABELS python
    TIMEOUT 900
    ENVIRONMENT "PYTHONPATH=${CMAKE_SOURCE_DIR}/tools/python;OCCWM_BIN=$<TARGET_FILE:occwm>;OCCWM_SOURCE_DIR=${CMAKE_SOURCE_DIR};OMP_NUM_THREADS=1${_binding_env}")
endforeach()

