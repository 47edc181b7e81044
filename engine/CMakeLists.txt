# airtree::types — the shared types (status, progress, volume, points, mesh) that io also uses;
# no Qhull, no threads.
set(AIRTREE_TYPES_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/status.cpp ${CMAKE_CURRENT_SOURCE_DIR}/src/volume.cpp)
add_library(airtree_types ${AIRTREE_TYPES_SOURCES})
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/include/airtree/version.h.in
               ${PROJECT_BINARY_DIR}/include/airtree/version.h @ONLY)
target_include_directories(airtree_types PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
airtree_library(airtree_types types)

# airtree::engine — the algorithm: no files, no printing, no global state. Only delaunay.cpp
# includes Qhull.
file(GLOB AIRTREE_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(REMOVE_ITEM AIRTREE_ENGINE_SOURCES ${AIRTREE_TYPES_SOURCES})
add_library(airtree_engine ${AIRTREE_ENGINE_SOURCES})
target_link_libraries(airtree_engine PUBLIC airtree_types Threads::Threads PRIVATE Qhull::qhull_r)
airtree_library(airtree_engine engine)
