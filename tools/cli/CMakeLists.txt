add_executable(occwm
  main.cpp
  cmd_synth.cpp
  cmd_stats.cpp
  cmd_render.cpp
  cmd_eval.cpp
  cmd_convert.cpp
  cmd_inspect.cpp
  inspect_graph.cpp
  inspect_snapshot.cpp
  cmd_predict.cpp
  cmd_bench.cpp
  load_option.cpp)
target_link_libraries(occwm PRIVATE occwm_project_options occwm::runtime occwm::synth occwm::render
  occwm::eval occwm::bench CLI11::CLI11 nlohmann_json::nlohmann_json spdlog::spdlog fmt::fmt OpenMP::OpenMP_CXX)
if(TARGET occwm::convert)
  target_link_libraries(occwm PRIVATE occwm::convert)
endif()
# inspect --graph walks the blocks' descriptions, which name the schema's generated types.
add_dependencies(occwm occwm_schemas)
target_include_directories(occwm PRIVATE ${OCCWM_GENERATED_DIR}/occwm/fbs)
target_compile_definitions(occwm PRIVATE OCCWM_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  OCCWM_VERSION_STRING="${PROJECT_VERSION}")
install(TARGETS occwm RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
