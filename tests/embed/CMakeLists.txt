# A host that embeds airtree with add_subdirectory and AIRTREE_SANITIZE=ON (ISSUE 16 item 11):
# it must compile and link against the instrumented libraries without adding any flag itself.
cmake_minimum_required(VERSION 3.25)
project(airtree_embed_host LANGUAGES C CXX)
set(AIRTREE_SOURCE_DIR "" CACHE PATH "airtree's source folder")
set(AIRTREE_SANITIZE ON)
set(AIRTREE_BUILD_TESTS OFF)
set(AIRTREE_BUILD_TOOLS OFF)
add_subdirectory(${AIRTREE_SOURCE_DIR} airtree)
add_executable(host host.cpp)
target_link_libraries(host PRIVATE airtree::io)  # io and the types: enough to prove the flags travel
