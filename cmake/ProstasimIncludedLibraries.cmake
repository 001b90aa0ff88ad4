# prostasim_link_included_libraries(target source): links target with the ProstaSim library of
# every "prostasim/<library>/..." header the source includes, so a stage or benchmark links what
# it uses and nothing more.
function(prostasim_link_included_libraries target source)
  file(STRINGS ${source} include_lines REGEX "^#include \"prostasim/[a-z]+/")
  set(libraries "")
  foreach(line ${include_lines})
    string(REGEX REPLACE "^#include \"prostasim/([a-z]+)/.*" "\\1" library "${line}")
    if(library MATCHES "^(fem|contact|needle|scenario|diagnosis|planning)$")
      list(APPEND libraries prostasim_solver_${library})
    else()
      list(APPEND libraries prostasim_${library})
    endif()
  endforeach()
  list(REMOVE_DUPLICATES libraries)
  target_link_libraries(${target} PRIVATE ${libraries})
endfunction()
