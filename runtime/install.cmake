# Installation: the runtime libraries, their C and C++ headers, a CMake package
# (find_package(occwm CONFIG) -> occwm::runtime, and occwm::runtime_static with the `static`
# component) and a pkg-config file (occwm.pc). The CLI and the schemas are installed by their
# own directories (tools/cli, the top level).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(OCCWM_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/occwm CACHE STRING
  "Where the CMake package files are installed (relative to the prefix)")

# Every public header but the optional Eigen adapter needs only the C / C++ standard library.
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/occwm
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")

install(TARGETS occwm_runtime EXPORT occwm-static-targets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(EXPORT occwm-static-targets NAMESPACE occwm:: DESTINATION ${OCCWM_INSTALL_CMAKEDIR})
if(TARGET occwm_runtime_shared)
  install(TARGETS occwm_runtime_shared EXPORT occwm-targets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} NAMELINK_COMPONENT Development
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(EXPORT occwm-targets NAMESPACE occwm:: DESTINATION ${OCCWM_INSTALL_CMAKEDIR})
endif()

if(TARGET occwm_runtime_shared)
  set(OCCWM_HAVE_SHARED ON)
else()
  set(OCCWM_HAVE_SHARED OFF)
endif()
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/occwmConfig.cmake.in
  ${PROJECT_BINARY_DIR}/package/occwmConfig.cmake
  INSTALL_DESTINATION ${OCCWM_INSTALL_CMAKEDIR})
# 0.x: a newer minor version may break the API, so only the same major.minor is compatible.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/package/occwmConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/package/occwmConfig.cmake
  ${PROJECT_BINARY_DIR}/package/occwmConfigVersion.cmake
  DESTINATION ${OCCWM_INSTALL_CMAKEDIR})

# pkg-config: `pkg-config --cflags --libs occwm` (shared), `--static` for the archive (its
# private dependencies: the C++ runtime, OpenMP, spdlog/fmt, zstd, flatbuffers).
# Relocatable: the prefix is found from the .pc file's own directory, so an install made with
# `cmake --install --prefix P` (or a copied tree) works wherever it lands.
if(IS_ABSOLUTE "${CMAKE_INSTALL_LIBDIR}" OR IS_ABSOLUTE "${CMAKE_INSTALL_INCLUDEDIR}")
  message(FATAL_ERROR "occwm.pc needs CMAKE_INSTALL_LIBDIR and CMAKE_INSTALL_INCLUDEDIR relative to the prefix")
endif()
file(RELATIVE_PATH OCCWM_PC_TO_PREFIX /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
configure_file(${PROJECT_SOURCE_DIR}/cmake/occwm.pc.in ${PROJECT_BINARY_DIR}/package/occwm.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/package/occwm.pc
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
