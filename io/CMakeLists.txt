# Mapped files, inflation, volume readers and mesh/mask/point writers. Never prints.
file(GLOB AIRTREE_IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(airtree_io STATIC ${AIRTREE_IO_SOURCES})
add_library(airtree::io ALIAS airtree_io)
target_include_directories(airtree_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(airtree_io PUBLIC airtree::engine PRIVATE ZLIB::ZLIB)
airtree_warnings(airtree_io)
