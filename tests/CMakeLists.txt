# One doctest executable per module: tests/test_<module>.cpp -> test_<module>.
# Label: unit by default; files named test_e2e_*.cpp get the e2e label.
add_library(airtree_test_main STATIC doctest_main.cpp)
target_link_libraries(airtree_test_main PUBLIC doctest::doctest)
target_compile_definitions(airtree_test_main PUBLIC
  AIRTREE_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
  AIRTREE_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
  AIRTREE_FUZZ_DIR="${PROJECT_SOURCE_DIR}/fuzz")
target_include_directories(airtree_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

file(GLOB AIRTREE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${AIRTREE_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE airtree_test_main airtree::io airtree::engine airtree::phantom)
  airtree_warnings(${name})
  add_test(NAME ${name} COMMAND ${name})
  if(name MATCHES "^test_e2e_")
    set_tests_properties(${name} PROPERTIES LABELS e2e TIMEOUT 900)
  else()
    set_tests_properties(${name} PROPERTIES LABELS unit TIMEOUT 600)
  endif()
endforeach()

# With the CLI built, the host's values are also compared with the CLI's report.
set(AIRTREE_CAPI_TEST_CLI "")
if(TARGET airtree)
  set(AIRTREE_CAPI_TEST_CLI $<TARGET_FILE:airtree>)
endif()
add_test(NAME capi_example COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_capi.sh
         $<TARGET_FILE:airtree_example_host> ${PROJECT_SOURCE_DIR} ${AIRTREE_CAPI_TEST_CLI})
set_tests_properties(capi_example PROPERTIES LABELS e2e TIMEOUT 600)
if(AIRTREE_INSTALL)
  add_test(NAME install_consumer COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_install.sh
           ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(install_consumer PROPERTIES LABELS e2e TIMEOUT 900)
endif()

add_test(NAME layering COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_layering.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(layering PROPERTIES LABELS unit)

if(TARGET airtree)
  add_test(NAME cli_contract COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli.sh $<TARGET_FILE:airtree> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli_contract PROPERTIES LABELS e2e TIMEOUT 600)
  add_test(NAME cli_usage COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli_usage.sh $<TARGET_FILE:airtree> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli_usage PROPERTIES LABELS e2e TIMEOUT 600)
  # Cohorts and quality control (docs/cohorts.md): qc against a nibabel-written box, batch on a
  # folder with a corrupt file, the Snakemake workflow (skipped without snakemake or nibabel).
  add_test(NAME cli_qc COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_qc.py $<TARGET_FILE:airtree>)
  set_tests_properties(cli_qc PROPERTIES LABELS unit SKIP_RETURN_CODE 77 TIMEOUT 300)
  add_test(NAME cli_batch COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_batch.sh $<TARGET_FILE:airtree> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli_batch PROPERTIES LABELS e2e TIMEOUT 600)
  add_test(NAME cli_workflow COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_workflow.sh $<TARGET_FILE:airtree> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli_workflow PROPERTIES LABELS e2e SKIP_RETURN_CODE 77 TIMEOUT 600)
  add_test(NAME cli_formats COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_formats.sh $<TARGET_FILE:airtree> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli_formats PROPERTIES LABELS e2e TIMEOUT 600)
endif()

# A host embedding airtree with add_subdirectory and AIRTREE_SANITIZE=ON links and runs
# (a sanitized build of io and the types: about a minute).
if(NOT AIRTREE_SANITIZE AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  add_test(NAME embed_sanitize COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_embed_sanitize.sh ${PROJECT_SOURCE_DIR}
                                       ${CMAKE_CURRENT_BINARY_DIR}/embed ${CMAKE_CXX_COMPILER})
  set_tests_properties(embed_sanitize PROPERTIES LABELS e2e TIMEOUT 1200)
endif()

# Development tool (not a test): scores the tree stage on a saved phantom reconstruction.
add_executable(tree_eval tree_eval.cpp)
target_link_libraries(tree_eval PRIVATE airtree::io airtree::engine airtree::phantom)
target_include_directories(tree_eval PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
