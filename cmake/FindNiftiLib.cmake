# Finds nifticlib's NIfTI-2 library (reads NIfTI-1 too).
# Why a module: Debian 12's /usr/share/cmake/NIFTI config points at a wrong library path and
# aborts configure even with QUIET, so find_package(NIFTI) must never be called.
# Links only nifti2: libniftiio exports the same symbol names with other structs.
find_path(NIFTILIB_INCLUDE_DIR nifti2_io.h PATH_SUFFIXES nifti)
find_library(NIFTILIB_NIFTI2_LIBRARY NAMES nifti2)
find_library(NIFTILIB_ZNZ_LIBRARY NAMES znz)
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(NiftiLib REQUIRED_VARS
  NIFTILIB_NIFTI2_LIBRARY NIFTILIB_ZNZ_LIBRARY NIFTILIB_INCLUDE_DIR)
if(NiftiLib_FOUND AND NOT TARGET NiftiLib::nifti2)
  add_library(NiftiLib::nifti2 INTERFACE IMPORTED)
  set_target_properties(NiftiLib::nifti2 PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${NIFTILIB_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${NIFTILIB_NIFTI2_LIBRARY};${NIFTILIB_ZNZ_LIBRARY};ZLIB::ZLIB;m")
endif()
