add_library(occwm_synth generator.cpp)
add_library(occwm::synth ALIAS occwm_synth)
target_include_directories(occwm_synth PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(occwm_synth PUBLIC occwm::runtime PRIVATE occwm_project_options)
