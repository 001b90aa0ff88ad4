# Every stages/<name>.cpp is one executable prostasim-<name with _ turned into ->, linking the
# libraries whose headers it includes.
include(ProstasimIncludedLibraries)
file(GLOB STAGE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(source ${STAGE_SOURCES})
  get_filename_component(stem ${source} NAME_WE)
  string(REPLACE "_" "-" stage_name ${stem})
  add_executable(prostasim-${stage_name} ${source})
  prostasim_link_included_libraries(prostasim-${stage_name} ${source})
  target_link_libraries(prostasim-${stage_name} PRIVATE CLI11::CLI11)
  list(APPEND PROSTASIM_STAGE_TARGETS prostasim-${stage_name})
endforeach()
set(PROSTASIM_STAGE_TARGETS ${PROSTASIM_STAGE_TARGETS} PARENT_SCOPE)
