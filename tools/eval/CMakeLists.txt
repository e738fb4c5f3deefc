add_library(occwm_eval baselines.cpp history_vote.cpp motion.cpp model_forecaster.cpp protocol.cpp report.cpp stats.cpp)
add_library(occwm::eval ALIAS occwm_eval)
target_include_directories(occwm_eval PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(occwm_eval
  PUBLIC occwm::runtime nlohmann_json::nlohmann_json
  PRIVATE occwm_project_options fmt::fmt OpenMP::OpenMP_CXX)
