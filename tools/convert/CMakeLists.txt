# occwm::convert: reference export (model.json + safetensors) -> .occwm model file.
# sha256 of the exported tensors (tensor_checks.cpp): Debian's libssl-dev.
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
add_library(occwm_convert
  aligned_builder.cpp
  block_builder.cpp
  config.cpp
  convert.cpp
  export_input.cpp
  metadata_builder.cpp
  rewrites.cpp
  safetensors.cpp
  tensor_checks.cpp
  tensor_pool.cpp
  tokenizer_builder.cpp
  world_builder.cpp
  geo_builder.cpp)
add_library(occwm::convert ALIAS occwm_convert)
add_dependencies(occwm_convert occwm_schemas)
target_include_directories(occwm_convert
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${OCCWM_GENERATED_DIR}/occwm/fbs)
target_compile_definitions(occwm_convert PRIVATE OCCWM_VERSION="${PROJECT_VERSION}")
target_link_libraries(occwm_convert
  PUBLIC occwm::runtime nlohmann_json::nlohmann_json
  PRIVATE occwm_project_options flatbuffers::flatbuffers OpenSSL::Crypto)
