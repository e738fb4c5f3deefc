# The pytest suite runs under Debian's interpreter (the one with python3-torch), with the
# freshly built CLI on hand for the cross-language checks. One ctest entry per test file, so
# ctest runs them in parallel and a failure names its file.
# The runtime's Python binding, when it is built: tests that use it then must find it (they skip
# only when OCCWM_RUNTIME_PYTHON is unset).
set(_binding_env "")
if(TARGET occwm_runtime_python)
  set(_binding_env ";OCCWM_RUNTIME_PYTHON=${OCCWM_PYTHON_MODULE_DIR}")
endif()
# ctest starts the costliest tests first (descending COST) when it has no timings of its own, as
# on CI's fresh clone; without this the long files, declared last, ran alone at the end of a -j2 run.
# Seconds measured on the 2-core machine (ctest -j1, 2026-12-18); the others default to 0.
set(_pytest_cost_test_benchmark_contract 257)
set(_pytest_cost_test_geo 123)
set(_pytest_cost_test_bench_engines 93)
set(_pytest_cost_test_quickstart 74)
set(_pytest_cost_test_train_loop 43)
set(_pytest_cost_test_aligned 60)
set(_pytest_cost_test_binding 31)
set(_pytest_cost_test_evaluate 27)
set(_pytest_cost_test_eval_sliding 23)
set(_pytest_cost_test_golden 20)
set(_pytest_cost_test_model_world 18)
set(_pytest_cost_test_runtime_agreement 15)
file(GLOB _pytest_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.py)
foreach(_file ${_pytest_files})
  get_filename_component(_name ${_file} NAME_WE)
  set(_cost 0)
  if(DEFINED _pytest_cost_${_name})
    set(_cost ${_pytest_cost_${_name}})
  endif()
  add_test(NAME pytest_${_name}
    COMMAND ${OCCWM_PYTHON} -m pytest -q -p no:cacheprovider ${_file}
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(pytest_${_name} PROPERTIES
    LABELS python
    TIMEOUT 900
    COST ${_cost}
    ENVIRONMENT "PYTHONPATH=${CMAKE_SOURCE_DIR}/tools/python;OCCWM_BIN=$<TARGET_FILE:occwm>;OCCWM_SOURCE_DIR=${CMAKE_SOURCE_DIR};OMP_NUM_THREADS=1${_binding_env}")
endforeach()

