include(GoogleTest)
# One gtest executable per area: tests/<area>/*_test.cpp, linking the area's library.
function(prostasim_area_tests area library)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*_test.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(${area}_tests ${sources})
  target_link_libraries(${area}_tests PRIVATE ${library} GTest::gtest GTest::gtest_main ${ARGN})
  target_include_directories(${area}_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
  set_target_properties(${area}_tests PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  target_compile_definitions(${area}_tests PRIVATE
    PROSTASIM_SHARED_DIR="${PROSTASIM_SHARED_DIR}"
    PROSTASIM_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    PROSTASIM_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
    PROSTASIM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  gtest_discover_tests(${area}_tests DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS ${area} ENVIRONMENT "PROSTASIM_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
endfunction()

prostasim_area_tests(pipeline prostasim_pipeline)
prostasim_area_tests(segmentation prostasim_segmentation NiftiLib::nifti2)
prostasim_area_tests(meshing prostasim_meshing)
prostasim_area_tests(solver prostasim_solver)

# Stage smoke and end-to-end tests are shell scripts: tests/stages/*.sh, run with the built bin/.
file(GLOB STAGE_TEST_SCRIPTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/stages/*.sh)
foreach(script ${STAGE_TEST_SCRIPTS})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME stage.${name} COMMAND bash ${script}
    WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  set_tests_properties(stage.${name} PROPERTIES LABELS stages
    ENVIRONMENT "PROSTASIM_BIN_DIR=${CMAKE_BINARY_DIR}/bin;PROSTASIM_SOURCE_DIR=${CMAKE_SOURCE_DIR};PROSTASIM_SHARED_DIR=${PROSTASIM_SHARED_DIR};PROSTASIM_WORK_DIR=${CMAKE_BINARY_DIR}/test-work")
  # A script's header may declare a shared case it makes ("# ctest-fixture-setup: NAME") or
  # uses ("# ctest-fixture: NAME"), so the phantom is meshed once per test run, not per script.
  file(STRINGS ${script} fixture_lines REGEX "^# ctest-fixture(-setup)?: ")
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
