# Inference engine tests (issue 5): kernels, sessions, golden parity, C API.
set(OCCWM_RUNTIME_TEST_DIR ${CMAKE_CURRENT_LIST_DIR})

# Test support: golden-weight models rebuilt in memory, a safetensors reader.
add_library(occwm_runtime_testlib STATIC
  ${OCCWM_RUNTIME_TEST_DIR}/test_full_recompute.cpp
  ${OCCWM_RUNTIME_TEST_DIR}/test_golden_model.cpp
  ${OCCWM_RUNTIME_TEST_DIR}/test_safetensors.cpp)
target_link_libraries(occwm_runtime_testlib
  PUBLIC occwm::runtime occwm_kernel_reference nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX
  PRIVATE occwm_project_options)
target_include_directories(occwm_runtime_testlib
  PUBLIC ${OCCWM_RUNTIME_TEST_DIR} ${OCCWM_RUNTIME_TEST_DIR}/../../runtime/src)
target_compile_definitions(occwm_runtime_testlib
  PRIVATE OCCWM_GOLDEN_DIR="${OCCWM_RUNTIME_TEST_DIR}/../golden")

function(occwm_runtime_test name)
  list(TRANSFORM ARGN PREPEND ${OCCWM_RUNTIME_TEST_DIR}/)
  occwm_gtest(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE occwm_runtime_testlib occwm::runtime OpenMP::OpenMP_CXX)
  target_include_directories(${name} PRIVATE ${OCCWM_RUNTIME_TEST_DIR}/../../runtime/src)
endfunction()

occwm_runtime_test(test_kernels test_kernels.cpp)
occwm_runtime_test(test_kernels_bf16 test_kernels_bf16.cpp)
occwm_runtime_test(test_gemm_int8 test_gemm_int8.cpp)
occwm_runtime_test(test_label_conv test_label_conv.cpp)
occwm_runtime_test(test_kernel_table test_kernel_table.cpp)
occwm_runtime_test(test_parity test_parity.cpp)
occwm_runtime_test(test_session test_session.cpp)
occwm_runtime_test(test_session_errors test_session_errors.cpp)
occwm_runtime_test(test_session_faults test_session_faults.cpp)
occwm_runtime_test(test_session_alloc test_session_alloc.cpp test_alloc_counter.cpp)
# A long stream on one session (OCCWM_SOAK_STEPS, default 1,000; scripts/soak.sh runs 10,000).
occwm_runtime_test(test_soak test_soak.cpp test_alloc_counter.cpp)
# Eight sessions sharing one Model on eight threads, C++ and C API (also under the tsan preset).
occwm_runtime_test(test_concurrency test_concurrency.cpp)
# The C header compiled as C11 (own flags: the project's warning set is C++-flavoured).
add_library(occwm_c_header_check STATIC ${OCCWM_RUNTIME_TEST_DIR}/test_c_api_header.c)
target_include_directories(occwm_c_header_check PRIVATE ${OCCWM_RUNTIME_TEST_DIR}/../../runtime/include)
target_compile_options(occwm_c_header_check PRIVATE -std=c11 -Wall -Wextra -Wpedantic -Werror)
occwm_runtime_test(test_c_api test_c_api.cpp)
target_link_libraries(test_c_api PRIVATE occwm_c_header_check)

# The C header's own example, cut from its opening comment (the lines indented under "Example"),
# compiled as C11 and run on the shipped default model (as model.occwm in its directory).
set(_hdr ${OCCWM_RUNTIME_TEST_DIR}/../../runtime/include/occwm/occwm.h)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_hdr})
file(READ ${_hdr} _hdr_text)
string(REGEX MATCH " \\* Example[^\n]*\n[^\n]*\n \\*\n(( \\*   [^\n]*\n)+)" _ex "${_hdr_text}")
if(NOT CMAKE_MATCH_1)
  message(FATAL_ERROR "occwm.h: no example found in its opening comment")
endif()
string(REGEX REPLACE " \\*   " "" _ex_body "${CMAKE_MATCH_1}")
set(_ex_dir ${CMAKE_CURRENT_BINARY_DIR}/c_header_example.d)
file(WRITE ${_ex_dir}/c_header_example.inc.tmp "${_ex_body}")
configure_file(${_ex_dir}/c_header_example.inc.tmp ${_ex_dir}/c_header_example.inc COPYONLY)
file(CREATE_LINK ${CMAKE_SOURCE_DIR}/models/roboocc-aligned-small.occwm ${_ex_dir}/model.occwm SYMBOLIC)
add_executable(c_header_example ${OCCWM_RUNTIME_TEST_DIR}/c_header_example.c)
target_include_directories(c_header_example PRIVATE ${_ex_dir})
target_compile_options(c_header_example PRIVATE -std=c11 -Wall -Wextra -Wpedantic -Werror)
target_link_libraries(c_header_example PRIVATE occwm::runtime)
add_test(NAME CApi.HeaderExampleRuns COMMAND c_header_example WORKING_DIRECTORY ${_ex_dir})
set_tests_properties(CApi.HeaderExampleRuns PROPERTIES LABELS cpp TIMEOUT 120)

# The same parity checks on the converted golden-weight model files (loader + converter +
# runtime end to end), when the model file fixture (model_file.cmake) is part of the build.
if(DEFINED OCCWM_TEST_MODELS_DIR)
  target_compile_definitions(test_c_api PRIVATE OCCWM_TEST_MODELS_DIR="${OCCWM_TEST_MODELS_DIR}")
  occwm_runtime_test(test_parity_file test_parity.cpp)
  target_compile_definitions(test_parity_file PRIVATE OCCWM_PARITY_FROM_FILE
    OCCWM_TEST_MODELS_DIR="${OCCWM_TEST_MODELS_DIR}")
  set(_rt_inc ${CMAKE_CURRENT_BINARY_DIR}/test_parity_file_fixture.cmake)
  file(WRITE ${_rt_inc}
    "if(DEFINED test_parity_file_TESTS)\n"
    "  set_tests_properties(\${test_parity_file_TESTS} PROPERTIES FIXTURES_REQUIRED occwm_test_models)\n"
    "endif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${_rt_inc})
endif()

# The roboocc-geo head: kernels vs reference, sessions.
occwm_runtime_test(test_geo test_geo.cpp)
occwm_runtime_test(test_geo_history test_geo_history.cpp)
occwm_runtime_test(test_aligned_session test_aligned_session.cpp)
occwm_runtime_test(test_aligned_kernels test_aligned_kernels.cpp)
occwm_runtime_test(test_aligned_isa test_aligned_isa.cpp)
# Session snapshots: bit-for-bit resume, every refusal (reads the snapshot's FlatBuffer itself).
occwm_runtime_test(test_snapshot test_snapshot.cpp)
target_include_directories(test_snapshot PRIVATE ${OCCWM_GENERATED_DIR}/occwm/fbs)
target_link_libraries(test_snapshot PRIVATE flatbuffers::flatbuffers PkgConfig::ZSTD)
add_dependencies(test_snapshot occwm_schemas)
