# libFuzzer targets, one per file parser. Build with the `fuzz` preset (clang).
function(occwm_fuzzer name)
  add_executable(${name} ${ARGN})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${name} PRIVATE occwm_project_options occwm::runtime)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/runtime/src)
endfunction()

occwm_fuzzer(fuzz_sequence fuzz_sequence.cpp)
occwm_fuzzer(fuzz_model fuzz_model.cpp)
occwm_fuzzer(fuzz_session fuzz_session.cpp)
occwm_fuzzer(fuzz_snapshot fuzz_snapshot.cpp)
