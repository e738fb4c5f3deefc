# Compile options applied to project targets only (never to dependencies).
add_library(occwm_project_options INTERFACE)
target_compile_options(occwm_project_options INTERFACE
  $<$<COMPILE_LANGUAGE:CXX,C>:-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
    -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Wdouble-promotion
    -Wformat=2 -Wimplicit-fallthrough>)
# Not every flag above applies to C.
target_compile_options(occwm_project_options INTERFACE
  $<$<COMPILE_LANGUAGE:C>:-Wno-old-style-cast>)
if(OCCWM_WERROR)
  target_compile_options(occwm_project_options INTERFACE -Werror)
endif()
if(OCCWM_NATIVE)
  target_compile_options(occwm_project_options INTERFACE -march=native)
endif()

if(OCCWM_SANITIZE)
  set(_san -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_compile_options(${_san})
  add_link_options(${_san})
endif()

if(OCCWM_TSAN)
  if(OCCWM_SANITIZE)
    message(FATAL_ERROR "OCCWM_TSAN and OCCWM_SANITIZE (ASan) cannot be combined")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

if(OCCWM_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "OCCWM_BUILD_FUZZERS needs clang (libFuzzer); use the `fuzz` preset")
  endif()
  # Instrument every project library for coverage feedback; the fuzz targets add the driver.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
