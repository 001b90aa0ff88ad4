include(GoogleTest)
# The folders tests read from, compiled into one file (support/test_paths.cpp) so no other test
# object depends on the clone's location.
add_library(prostasim_test_paths STATIC support/test_paths.cpp)
target_include_directories(prostasim_test_paths PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_compile_definitions(prostasim_test_paths PRIVATE
  PROSTASIM_SHARED_DIR="${PROSTASIM_SHARED_DIR}"
  PROSTASIM_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
  PROSTASIM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# One gtest executable per library: tests/<folder>/*_test.cpp, linking only that library (and
# what it depends on). Test helpers live in tests/support/ (namespace prostasim::testing).
function(prostasim_library_tests name folder library)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(${name}_tests ${sources})
  target_link_libraries(${name}_tests PRIVATE ${library} prostasim_test_paths GTest::gtest GTest::gtest_main ${ARGN})
  target_include_directories(${name}_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
  set_target_properties(${name}_tests PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  gtest_discover_tests(${name}_tests DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS ${folder} ENVIRONMENT "PROSTASIM_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
endfunction()

prostasim_library_tests(pipeline pipeline prostasim_pipeline)
prostasim_library_tests(segmentation segmentation prostasim_segmentation NiftiLib::nifti2)
prostasim_library_tests(meshing meshing prostasim_meshing)

# The rigid-medium needle (a tissue-free check of the needle coupling) serves the needle and
# scenario tests and the needle benchmark; the product does not use it.
add_library(prostasim_needle_stiff_medium STATIC support/needle_stiff_medium.cpp)
target_include_directories(prostasim_needle_stiff_medium PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(prostasim_needle_stiff_medium PUBLIC prostasim_solver_needle)

prostasim_library_tests(fem solver/fem prostasim_solver_fem)
prostasim_library_tests(contact solver/contact prostasim_solver_contact)
prostasim_library_tests(needle solver/needle prostasim_solver_needle prostasim_needle_stiff_medium)
prostasim_library_tests(scenario solver/scenario prostasim_solver_scenario prostasim_needle_stiff_medium)
prostasim_library_tests(diagnosis solver/diagnosis prostasim_solver_diagnosis)
prostasim_library_tests(planning solver/planning prostasim_solver_planning)

# The architecture: no source includes a header of a library above its own ...
add_test(NAME architecture.include_layers
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/architecture/check_layers.py ${CMAKE_SOURCE_DIR} layers)
set_tests_properties(architecture.include_layers PROPERTIES LABELS architecture)
# ... and every stage main stays short (a header comment, numbered steps, the logic in libraries).
add_test(NAME architecture.stage_main_length
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/architecture/check_layers.py ${CMAKE_SOURCE_DIR} stage-length)
set_tests_properties(architecture.stage_main_length PROPERTIES LABELS architecture)
# ... and every library's files open only the library's own namespace (prostasim::<library>).
add_test(NAME architecture.namespaces_follow_folders
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/architecture/check_layers.py ${CMAKE_SOURCE_DIR} namespaces)
set_tests_properties(architecture.namespaces_follow_folders PROPERTIES LABELS architecture)

# Stage smoke and end-to-end tests are shell scripts: tests/stages/*.sh, run with the built bin/.
file(GLOB STAGE_TEST_SCRIPTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/stages/*.sh)
foreach(script ${STAGE_TEST_SCRIPTS})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME stage.${name} COMMAND bash ${script}
    WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  # A script exits 77 to say it was skipped (e.g. a peer program that is not installed).
  set_tests_properties(stage.${name} PROPERTIES LABELS stages SKIP_RETURN_CODE 77
    ENVIRONMENT "PROSTASIM_BIN_DIR=${CMAKE_BINARY_DIR}/bin;PROSTASIM_SOURCE_DIR=${CMAKE_SOURCE_DIR};PROSTASIM_SHARED_DIR=${PROSTASIM_SHARED_DIR};PROSTASIM_WORK_DIR=${CMAKE_BINARY_DIR}/test-work")
  # A script's header may declare a shared case it makes ("# ctest-fixture-setup: NAME") or
  # uses ("# ctest-fixture: NAME"), so the phantom is meshed once per test run, not per script.
  file(STRINGS ${script} fixture_lines REGEX "^# ctest-fixture(-setup)?: ")
  # "# ctest-label: NAME" adds a label (e.g. real: the tests on real label maps, ctest -L real).
  file(STRINGS ${script} label_lines REGEX "^# ctest-label: ")
  # "# ctest-cost: SECONDS" (its run time on the 2-core machine) makes ctest start the longest
  # scripts first: a fresh clone has no cost data of an earlier run, and a 200 s script started
  # last runs alone at the end of the test phase.
  file(STRINGS ${script} cost_lines REGEX "^# ctest-cost: ")
  foreach(line ${cost_lines})
    string(REGEX REPLACE "^# ctest-cost: *" "" cost "${line}")
    set_property(TEST stage.${name} PROPERTY COST ${cost})
  endforeach()
  foreach(line ${label_lines})
    string(REGEX REPLACE "^# ctest-label: *" "" label "${line}")
    set_property(TEST stage.${name} APPEND PROPERTY LABELS ${label})
  endforeach()
  foreach(line ${fixture_lines})
    string(REGEX REPLACE "^# ctest-fixture(-setup)?: *" "" fixture "${line}")
    if(line MATCHES "^# ctest-fixture-setup:")
      set_property(TEST stage.${name} APPEND PROPERTY FIXTURES_SETUP ${fixture})
    else()
      set_property(TEST stage.${name} APPEND PROPERTY FIXTURES_REQUIRED ${fixture})
    endif()
  endforeach()
endforeach()

add_subdirectory(fuzz)
