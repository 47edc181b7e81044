# The synthetic phantom (used by the CLI, the tests and the benchmark).
file(GLOB AIRTREE_PHANTOM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/phantom/*.cpp)
add_library(airtree_phantom STATIC ${AIRTREE_PHANTOM_SOURCES})
add_library(airtree::phantom ALIAS airtree_phantom)
target_include_directories(airtree_phantom PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/phantom/include)
target_link_libraries(airtree_phantom PUBLIC airtree::engine)
airtree_warnings(airtree_phantom)

if(AIRTREE_BUILD_TOOLS)
  file(GLOB AIRTREE_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
  add_executable(airtree ${AIRTREE_CLI_SOURCES})
  target_link_libraries(airtree PRIVATE airtree::io airtree::engine airtree::phantom ZLIB::ZLIB)
  airtree_warnings(airtree)

  # Per-generation, per-stage diagnosis on the phantom (issue 10).
  add_executable(airtree-diagnose ${CMAKE_CURRENT_SOURCE_DIR}/diagnose/airtree_diagnose.cpp)
  target_link_libraries(airtree-diagnose PRIVATE airtree::engine airtree::phantom)
  airtree_warnings(airtree-diagnose)

  # Benchmarks (measure, never assert timing): tools/bench/<name>.cpp -> <name>.
  file(GLOB AIRTREE_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
  foreach(src ${AIRTREE_BENCH_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE airtree::io airtree::engine airtree::phantom)
    airtree_warnings(${name})
  endforeach()
endif()
