# The algorithm: no files, no printing, no global state. Only mesh_delaunay.cpp includes Qhull.
file(GLOB AIRTREE_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(airtree_engine STATIC ${AIRTREE_ENGINE_SOURCES})
add_library(airtree::engine ALIAS airtree_engine)
target_include_directories(airtree_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(airtree_engine PUBLIC Threads::Threads PRIVATE Qhull::qhull_r)
airtree_warnings(airtree_engine)
