# A tiny host built against an installed airtree: find_package(airtree 0.2 REQUIRED) and the
# exported targets, as a user's project would use them (tests/test_install.sh builds it).
cmake_minimum_required(VERSION 3.25)
project(airtree_consumer LANGUAGES C CXX)
find_package(airtree 0.2 REQUIRED)
add_executable(consumer_cpp consumer.cpp)
set_target_properties(consumer_cpp PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
target_link_libraries(consumer_cpp PRIVATE airtree::io airtree::engine)
add_executable(consumer_c consumer.c)
target_link_libraries(consumer_c PRIVATE airtree::c)
