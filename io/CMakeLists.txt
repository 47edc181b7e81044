# Mapped files, inflation, volume readers and mesh/mask/point writers. Never prints. Depends on the
# shared types only, never on the algorithm.
file(GLOB AIRTREE_IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(airtree_io ${AIRTREE_IO_SOURCES})
target_include_directories(airtree_io PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(airtree_io PUBLIC airtree::types PRIVATE ZLIB::ZLIB)
airtree_library(airtree_io io)
