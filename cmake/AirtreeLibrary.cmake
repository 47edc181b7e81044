# airtree_library(TARGET EXPORT_NAME): the properties every airtree library shares: the exported
# name (airtree::<EXPORT_NAME>), the version and SOVERSION of a shared build (the SOVERSION is the
# minor version while the major is 0: 0.x releases may break the ABI), an install RPATH of
# $ORIGIN (an installed shared library finds its airtree siblings wherever the prefix is, so a
# consumer needs no LD_LIBRARY_PATH), and the warnings.
function(airtree_library target export_name)
  add_library(airtree::${export_name} ALIAS ${target})
  set_target_properties(${target} PROPERTIES
    EXPORT_NAME ${export_name}
    VERSION ${PROJECT_VERSION}
    SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
    INSTALL_RPATH "$ORIGIN")
  airtree_warnings(${target})
  set_property(GLOBAL APPEND PROPERTY AIRTREE_LIBRARIES ${target})
endfunction()
