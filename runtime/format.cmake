# The model file loader (.occwm, schema/occwm.fbs): included by runtime/CMakeLists.txt.
target_sources(occwm_runtime_objects PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/format/model_file/aligned.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/format/model_file/blocks.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/format/model_file/checksum.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/format/model_file/geo.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/format/model_file/layout.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/format/model_file/load.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/format/model_file/reader.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/format/model_file/tokenizer.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/format/model_file/world.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/format/sequence/io.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/format/sequence/trailer.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/format/snapshot/file.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/format/zstd_codec.cpp)
