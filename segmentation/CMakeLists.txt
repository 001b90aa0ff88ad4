file(GLOB SEGMENTATION_SOURCES CONFIGURE_DEPENDS src/*.cpp)
add_library(prostasim_segmentation ${SEGMENTATION_SOURCES})
target_include_directories(prostasim_segmentation PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
# zlib and libbz2 decode NRRD gzip and bzip2 payloads (teem's own readers leak on damaged data).
find_package(BZip2 REQUIRED)
target_link_libraries(prostasim_segmentation PUBLIC prostasim_pipeline Eigen3::Eigen
  PRIVATE NiftiLib::nifti2 Teem::teem ZLIB::ZLIB BZip2::BZip2)
