# Synthetic benchmark generator (tools/synth).
occwm_gtest(test_synth test_synth.cpp)
target_link_libraries(test_synth PRIVATE occwm::synth occwm::runtime nlohmann_json::nlohmann_json)

occwm_gtest(test_observer test_observer.cpp)
target_link_libraries(test_observer PRIVATE occwm::synth occwm::eval occwm::runtime)
