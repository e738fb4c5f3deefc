add_subdirectory(cpp)
add_subdirectory(install)
add_subdirectory(python)
