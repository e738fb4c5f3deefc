# The C embedding example (a firmware-like fixed-rate loop over the C API).
add_executable(occwm_embed main.c)
target_link_libraries(occwm_embed PRIVATE occwm::runtime)
if(OCCWM_WERROR)
  target_compile_options(occwm_embed PRIVATE -Wall -Wextra -Wpedantic -Werror)
endif()
set_target_properties(occwm_embed PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON
  LINKER_LANGUAGE CXX)
