# CGAL and gmsh headers stay inside this folder's .cpp files (one CGAL Mesh_3 TU costs ~45 s, 3 GB).
file(GLOB MESHING_SOURCES CONFIGURE_DEPENDS src/*.cpp)
add_library(prostasim_meshing ${MESHING_SOURCES})
target_include_directories(prostasim_meshing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(prostasim_meshing PUBLIC prostasim_segmentation Eigen3::Eigen
  PRIVATE CGAL::CGAL Gmsh::gmsh)
