add_subdirectory(embed_c)
