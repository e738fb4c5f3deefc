add_subdirectory(synth)
add_subdirectory(render)
add_subdirectory(eval)
add_subdirectory(cli)
