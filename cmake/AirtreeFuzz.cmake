# AIRTREE_BUILD_FUZZERS=ON: instrument every library for coverage (the fuzz targets link with
# -fsanitize=fuzzer in fuzz/CMakeLists.txt); without this libFuzzer would fuzz the readers blind.
if(AIRTREE_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "AIRTREE_BUILD_FUZZERS needs clang (CC=clang CXX=clang++)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
