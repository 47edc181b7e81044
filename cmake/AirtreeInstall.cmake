# cmake --install: the libraries with their exported targets (airtree::types, airtree::engine,
# airtree::io, airtree::c), the public headers, airtreeConfig.cmake + airtreeConfigVersion.cmake
# (find_package(airtree 0.2 REQUIRED)) and airtree.pc for pkg-config.
include(CMakePackageConfigHelpers)

get_property(airtree_libraries GLOBAL PROPERTY AIRTREE_LIBRARIES)
install(TARGETS ${airtree_libraries} EXPORT airtreeTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/engine/include/airtree ${PROJECT_SOURCE_DIR}/io/include/airtree
                  ${PROJECT_SOURCE_DIR}/tools/capi/include/airtree
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(FILES ${PROJECT_BINARY_DIR}/include/airtree/version.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/airtree)
if(TARGET airtree)
  install(TARGETS airtree RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

set(AIRTREE_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/airtree)
install(EXPORT airtreeTargets NAMESPACE airtree:: DESTINATION ${AIRTREE_CMAKE_DIR})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/airtreeConfig.cmake.in
  ${PROJECT_BINARY_DIR}/airtreeConfig.cmake INSTALL_DESTINATION ${AIRTREE_CMAKE_DIR})
# 0.x: a consumer asking for 0.2 accepts 0.2.y only (minor versions may break the API).
write_basic_package_version_file(${PROJECT_BINARY_DIR}/airtreeConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/airtreeConfig.cmake ${PROJECT_BINARY_DIR}/airtreeConfigVersion.cmake
        DESTINATION ${AIRTREE_CMAKE_DIR})

# pkg-config: the C API library and what it needs (static builds need the private libraries).
# The prefix is relative to the .pc file, so the installed tree can be moved (or installed with
# cmake --install --prefix) and still be found.
file(RELATIVE_PATH AIRTREE_PC_TO_PREFIX "/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/")
configure_file(${PROJECT_SOURCE_DIR}/cmake/airtree.pc.in ${PROJECT_BINARY_DIR}/airtree.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/airtree.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
