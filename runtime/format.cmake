# The model file loader (.occwm, schema/occwm.fbs): included by runtime/CMakeLists.txt.
target_sources(occwm_runtime_objects PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/model_file_blocks.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/model_file_checksum.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/model_file_aligned.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/model_file_geo.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/model_file_layout.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/model_file_load.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/model_file_reader.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/model_file_tokenizer.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/model_file_world.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/format/snapshot_file.cpp)
