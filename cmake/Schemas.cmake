# Generates C++ headers from the FlatBuffers schemas in schema/ into the build tree.
set(OCCWM_SCHEMA_DIR ${CMAKE_SOURCE_DIR}/schema)
set(OCCWM_GENERATED_DIR ${CMAKE_BINARY_DIR}/generated)
file(MAKE_DIRECTORY ${OCCWM_GENERATED_DIR}/occwm/fbs)

function(occwm_flatbuffers_cpp name)
  set(fbs ${OCCWM_SCHEMA_DIR}/${name}.fbs)
  set(out ${OCCWM_GENERATED_DIR}/occwm/fbs/${name}_generated.h)
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${FLATC} --cpp --scoped-enums -o ${OCCWM_GENERATED_DIR}/occwm/fbs ${fbs}
    DEPENDS ${fbs} ${FLATC}
    COMMENT "flatc ${name}.fbs")
  set_property(GLOBAL APPEND PROPERTY OCCWM_GENERATED_HEADERS ${out})
endfunction()

occwm_flatbuffers_cpp(occseq)
occwm_flatbuffers_cpp(occwm)
occwm_flatbuffers_cpp(occsnap)
get_property(_headers GLOBAL PROPERTY OCCWM_GENERATED_HEADERS)
add_custom_target(occwm_schemas DEPENDS ${_headers})
