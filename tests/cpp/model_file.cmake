# The model file (.occwm): loader, converter, inspect. Included from tests/cpp/CMakeLists.txt.
#
# Fixture `occwm_test_models`: the reference's golden weights exported by
# `python3 -m occwm.golden --weights-only --weights-out` and converted by `occwm convert` into
#   ${CMAKE_BINARY_DIR}/test-models/<preset>-<variant>.occwm
# (small-roboocc, small-occworld, small-ccsa-only, small-hsta-only, and paper-roboocc unless
# OCCWM_TEST_MODELS_PAPER is OFF); the exports stay in test-models/exports/<preset>/<variant>.
# Any test can use them with FIXTURES_REQUIRED occwm_test_models.
set(_mf_repo ${CMAKE_CURRENT_LIST_DIR}/../..)
get_filename_component(_mf_repo ${_mf_repo} ABSOLUTE)
option(OCCWM_TEST_MODELS_PAPER "Also make the paper-roboocc test model (70 MB, ~10 s more)" ON)
set(OCCWM_TEST_MODELS_DIR ${CMAKE_BINARY_DIR}/test-models CACHE INTERNAL "")
set(_mf_dir ${OCCWM_TEST_MODELS_DIR})
set(_mf_models small/roboocc small/occworld small/ccsa-only small/hsta-only)
set(_mf_presets small)
if(OCCWM_TEST_MODELS_PAPER)
  list(APPEND _mf_models paper/roboocc)
  set(_mf_presets small,paper)
endif()

add_test(NAME model_file_make_exports
  COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${_mf_repo}/tools/python OMP_NUM_THREADS=1
    ${OCCWM_PYTHON} -m occwm.golden --weights-only --weights-out ${_mf_dir}/exports
    --presets ${_mf_presets})
set_tests_properties(model_file_make_exports PROPERTIES
  FIXTURES_SETUP occwm_test_exports LABELS "cpp;model_file" TIMEOUT 900)

foreach(_m ${_mf_models})
  string(REPLACE "/" "-" _n ${_m})
  add_test(NAME model_file_convert_${_n}
    COMMAND $<TARGET_FILE:occwm> convert ${_mf_dir}/exports/${_m} -o ${_mf_dir}/${_n}.occwm)
  set_tests_properties(model_file_convert_${_n} PROPERTIES
    FIXTURES_REQUIRED occwm_test_exports FIXTURES_SETUP occwm_test_models
    LABELS "cpp;model_file" TIMEOUT 300)
endforeach()

# An independent reader: flatc decodes a converted file against the schema.
add_test(NAME model_file_flatc_decode
  COMMAND ${FLATC} --json --strict-json --raw-binary -o ${_mf_dir}/flatc
    ${_mf_repo}/schema/occwm.fbs -- ${_mf_dir}/small-roboocc.occwm)
set_tests_properties(model_file_flatc_decode PROPERTIES
  FIXTURES_REQUIRED occwm_test_models LABELS "cpp;model_file")
add_test(NAME model_file_inspect
  COMMAND $<TARGET_FILE:occwm> inspect --json ${_mf_dir}/small-roboocc.occwm)
set_tests_properties(model_file_inspect PROPERTIES
  FIXTURES_REQUIRED occwm_test_models LABELS "cpp;model_file"
  PASS_REGULAR_EXPRESSION "\"checksum\"")

# GoogleTest suites on the fixture's models. gtest discovery happens at build time, so the
# fixture is attached to each discovered test by an include file that runs after discovery.
set(_mf_defs OCCWM_TEST_MODELS_DIR="${_mf_dir}" OCCWM_SCHEMA_FILE="${_mf_repo}/schema/occwm.fbs"
  OCCWM_CLI="$<TARGET_FILE:occwm>" OCCWM_TEST_MODELS_PAPER=$<BOOL:${OCCWM_TEST_MODELS_PAPER}>)
function(occwm_model_file_gtest name)
  occwm_gtest(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE occwm::runtime occwm::convert flatbuffers::flatbuffers
    nlohmann_json::nlohmann_json)
  target_compile_definitions(${name} PRIVATE ${_mf_defs})
  target_include_directories(${name} PRIVATE ${OCCWM_GENERATED_DIR}/occwm/fbs)
  add_dependencies(${name} occwm_schemas)
  set(_inc ${CMAKE_CURRENT_BINARY_DIR}/${name}_fixture.cmake)
  file(WRITE ${_inc}
    "if(DEFINED ${name}_TESTS)\n"
    "  set_tests_properties(\${${name}_TESTS} PROPERTIES FIXTURES_REQUIRED occwm_test_models)\n"
    "endif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${_inc})
endfunction()

occwm_model_file_gtest(test_model_file
  ${CMAKE_CURRENT_LIST_DIR}/test_model_file_roundtrip.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_model_file_malformed.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_model_file_geo.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_model_file_aligned.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_model_file_helpers.cpp)
target_compile_definitions(test_model_file PRIVATE OCCWM_REPO_DIR="${_mf_repo}")
occwm_model_file_gtest(test_convert
  ${CMAKE_CURRENT_LIST_DIR}/test_convert.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_convert_aligned.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_convert_safetensors.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_model_file_helpers.cpp)
target_compile_definitions(test_convert PRIVATE OCCWM_REPO_DIR="${_mf_repo}")
