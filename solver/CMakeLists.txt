# CHOLMOD stays inside the solver's .cpp files.
file(GLOB SOLVER_SOURCES CONFIGURE_DEPENDS src/*.cpp)
if(NOT SOLVER_SOURCES)
  # Why: a library folder may be empty early on; keep the tree configurable.
  set(SOLVER_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/../pipeline/src/empty_translation_unit.cpp)
endif()
add_library(prostasim_solver ${SOLVER_SOURCES})
target_include_directories(prostasim_solver PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(prostasim_solver PUBLIC prostasim_meshing Eigen3::Eigen
  PRIVATE Cholmod::cholmod Threads::Threads)
