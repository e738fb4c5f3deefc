add_library(occwm_eval eval.cpp)
add_library(occwm::eval ALIAS occwm_eval)
target_include_directories(occwm_eval PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(occwm_eval PUBLIC occwm::runtime PRIVATE occwm_project_options)
