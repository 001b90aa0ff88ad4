# Finds teem, the reference NRRD library (Debian: libteem-dev).
# Why a module: Debian 12's /usr/lib/Teem-1.12.0/TeemConfig.cmake imports libteem from the
# package's build folder (/build/teem-.../libteem.so.1.12.0), which does not exist on any machine.
find_path(TEEM_INCLUDE_DIR teem/nrrd.h)
find_library(TEEM_LIBRARY NAMES teem)
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(Teem REQUIRED_VARS TEEM_LIBRARY TEEM_INCLUDE_DIR)
if(Teem_FOUND AND NOT TARGET Teem::teem)
  add_library(Teem::teem INTERFACE IMPORTED)
  set_target_properties(Teem::teem PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${TEEM_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${TEEM_LIBRARY}")
endif()
