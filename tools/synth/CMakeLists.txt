add_library(occwm_synth
  dataset.cpp
  furniture.cpp
  generator.cpp
  layout.cpp
  layout_groups.cpp
  layout_objects.cpp
  layout_planner.cpp
  layout_rooms.cpp
  local_grid.cpp
  mono_observer.cpp
  observer.cpp
  people.cpp
  raster.cpp
  room_builder.cpp
  trajectory.cpp
  visibility.cpp)
add_library(occwm::synth ALIAS occwm_synth)
target_include_directories(occwm_synth PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(occwm_synth
  PUBLIC occwm::runtime
  PRIVATE occwm_project_options nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
