# airtree::c — the C API (capi/include/airtree/airtree.h): a composer of io and the pipeline for
# hosts in C or any language with a C FFI. Always built: it is part of the installed library.
add_library(airtree_c ${CMAKE_CURRENT_SOURCE_DIR}/capi/airtree_c.cpp)
target_include_directories(airtree_c PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/capi/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(airtree_c PUBLIC airtree::types PRIVATE airtree::io airtree::engine)
airtree_library(airtree_c c)

# The example C host (tools/examples/host.c), built and run by the tests.
if(AIRTREE_BUILD_EXAMPLES)
  add_executable(airtree_example_host ${CMAKE_CURRENT_SOURCE_DIR}/examples/host.c)
  target_link_libraries(airtree_example_host PRIVATE airtree::c)
  set_target_properties(airtree_example_host PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
endif()

if(NOT (AIRTREE_BUILD_TOOLS OR AIRTREE_BUILD_TESTS))
  return()
endif()

# The synthetic phantom (used by the CLI, the tests and the benchmark).
file(GLOB AIRTREE_PHANTOM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/phantom/*.cpp)
add_library(airtree_phantom STATIC ${AIRTREE_PHANTOM_SOURCES})
add_library(airtree::phantom ALIAS airtree_phantom)
target_include_directories(airtree_phantom PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/phantom/include)
target_link_libraries(airtree_phantom PUBLIC airtree::engine PRIVATE airtree::io)  # io: the truth JSON's atomic write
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
endif()

# Benchmarks (measure, never assert timing): tools/bench/<name>.cpp -> <name>.
if(AIRTREE_BUILD_BENCHMARKS)
  file(GLOB AIRTREE_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
  foreach(src ${AIRTREE_BENCH_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE airtree::io airtree::engine airtree::phantom)
    airtree_warnings(${name})
  endforeach()
endif()
