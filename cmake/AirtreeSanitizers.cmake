# AIRTREE_SANITIZE=ON: ASan + UBSan for everything airtree builds, and as usage requirements of
# its libraries, so that a host that embeds airtree with add_subdirectory (or links the exported
# targets) compiles and links with the same runtime. Without the latter the instrumented static
# libraries leave the host's link with undefined __asan_* / __ubsan_* symbols.
set(AIRTREE_SANITIZER_COMPILE_OPTIONS -fsanitize=address,undefined -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined)
set(AIRTREE_SANITIZER_LINK_OPTIONS -fsanitize=address,undefined)

if(AIRTREE_SANITIZE)
  add_compile_options(${AIRTREE_SANITIZER_COMPILE_OPTIONS})
  add_link_options(${AIRTREE_SANITIZER_LINK_OPTIONS})

  # Runs once the whole airtree tree is configured (its library targets exist by then).
  function(airtree_sanitizer_usage_requirements)
    foreach(lib airtree_types airtree_engine airtree_io airtree_phantom)
      if(TARGET ${lib})
        get_target_property(kind ${lib} TYPE)
        if(NOT kind STREQUAL "INTERFACE_LIBRARY")
          target_compile_options(${lib} INTERFACE ${AIRTREE_SANITIZER_COMPILE_OPTIONS})
          target_link_options(${lib} INTERFACE ${AIRTREE_SANITIZER_LINK_OPTIONS})
        endif()
      endif()
    endforeach()
  endfunction()
  cmake_language(DEFER DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR} CALL airtree_sanitizer_usage_requirements)
endif()
