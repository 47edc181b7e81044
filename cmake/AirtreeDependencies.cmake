# Every dependency comes from the system (Debian: zlib1g-dev, libqhull-dev, doctest-dev).
# Nothing is downloaded at build time.
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Qhull CONFIG REQUIRED)
if(NOT TARGET Qhull::qhull_r)
  message(FATAL_ERROR "Qhull was found but has no Qhull::qhull_r target (install libqhull-dev)")
endif()
if(AIRTREE_BUILD_TESTS)
  find_package(doctest CONFIG REQUIRED)
endif()
