# The Python binding of the runtime (pybind11): module occwm_runtime, built into
# ${CMAKE_BINARY_DIR}/python so that the build tree is importable:
#   PYTHONPATH=build/python /usr/bin/python3 -c "import occwm_runtime"
# (tools/python/occwm/runtime.py finds it there by itself). It is built for the interpreter of
# OCCWM_PYTHON (Debian's /usr/bin/python3, the one the reference and the tests use).
set(PYTHON_EXECUTABLE ${OCCWM_PYTHON})
set(Python_EXECUTABLE ${OCCWM_PYTHON})
set(PYBIND11_FINDPYTHON OFF)
find_package(pybind11 2.10 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(WARNING "pybind11 not found (Debian: pybind11-dev python3-dev): the Python binding "
                  "occwm_runtime is not built")
  return()
endif()
pybind11_add_module(occwm_runtime_python MODULE NO_EXTRAS occwm_runtime.cpp)
target_link_libraries(occwm_runtime_python PRIVATE occwm_project_options occwm::runtime)
target_compile_definitions(occwm_runtime_python PRIVATE OCCWM_VERSION_STRING="${PROJECT_VERSION}")
set_target_properties(occwm_runtime_python PROPERTIES
  OUTPUT_NAME occwm_runtime
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
set(OCCWM_PYTHON_MODULE_DIR ${CMAKE_BINARY_DIR}/python CACHE INTERNAL "where occwm_runtime is built")
