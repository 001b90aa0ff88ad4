# The solver is five libraries, each in its own folder with include/prostasim/<name>/ (public
# headers) and src/ (sources and internal headers). Dependencies point one way:
#   meshing <- fem <- contact <- scenario <- diagnosis;  pipeline <- needle <- scenario.
function(prostasim_solver_library name)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}/src/*.cpp)
  add_library(prostasim_solver_${name} ${sources})
  target_include_directories(prostasim_solver_${name}
    PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/${name}/include
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/${name}/src)
  target_link_libraries(prostasim_solver_${name} PUBLIC ${ARGN})
endfunction()

# CHOLMOD stays inside fem's .cpp files.
prostasim_solver_library(fem prostasim_meshing Eigen3::Eigen)
target_link_libraries(prostasim_solver_fem PRIVATE Cholmod::cholmod Threads::Threads)
prostasim_solver_library(contact prostasim_solver_fem)
prostasim_solver_library(needle prostasim_pipeline Eigen3::Eigen)
prostasim_solver_library(scenario prostasim_solver_contact prostasim_solver_needle)
prostasim_solver_library(diagnosis prostasim_solver_scenario)
prostasim_solver_library(planning prostasim_solver_scenario)
