# One libFuzzer target per reader: fuzz/fuzz_<reader>.cpp defines LLVMFuzzerTestOneInput.
# Seed corpora in fuzz/corpus/<reader>/, past crashers in fuzz/crashers/<reader>/ (kept forever),
# dictionaries in fuzz/<reader>.dict.
#  - AIRTREE_BUILD_TESTS: replay_<reader> (any compiler) runs every corpus and crasher file once,
#    registered as a CTest test labelled fuzz-replay.
#  - AIRTREE_BUILD_FUZZERS (clang): fuzz_<reader> linked with -fsanitize=fuzzer.
file(GLOB AIRTREE_FUZZ_TARGETS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
foreach(src ${AIRTREE_FUZZ_TARGETS})
  get_filename_component(name ${src} NAME_WE)
  string(REGEX REPLACE "^fuzz_" "" reader ${name})
  if(AIRTREE_BUILD_TESTS)
    add_executable(replay_${reader} ${src} replay_main.cpp)
    target_link_libraries(replay_${reader} PRIVATE airtree::io airtree::engine)
    airtree_warnings(replay_${reader})
    add_test(NAME fuzz_replay_${reader}
             COMMAND replay_${reader} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${reader}
                     ${CMAKE_CURRENT_SOURCE_DIR}/crashers/${reader})
    set_tests_properties(fuzz_replay_${reader} PROPERTIES LABELS fuzz-replay TIMEOUT 600)
  endif()
  if(AIRTREE_BUILD_FUZZERS)
    if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
      message(FATAL_ERROR "AIRTREE_BUILD_FUZZERS needs clang (CXX=clang++)")
    endif()
    add_executable(fuzz_${reader} ${src})
    target_compile_options(fuzz_${reader} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${reader} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(fuzz_${reader} PRIVATE airtree::io airtree::engine)
  endif()
endforeach()
