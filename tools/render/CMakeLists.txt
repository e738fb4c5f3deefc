add_library(occwm_render render.cpp compose.cpp font.cpp png.cpp)
add_library(occwm::render ALIAS occwm_render)
target_include_directories(occwm_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(occwm_render PUBLIC occwm::runtime PRIVATE occwm_project_options PNG::PNG)
