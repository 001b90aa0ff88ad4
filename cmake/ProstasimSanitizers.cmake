# Instrumented builds (never the default):
#   -DPROSTASIM_SANITIZE=address,undefined   the whole tree under ASan+UBSan (scripts/sanitize.sh)
#   -DPROSTASIM_FUZZ=ON                      clang only: the tree built with
#                                            -fsanitize=fuzzer-no-link,address,undefined so the
#                                            fuzz targets in tests/fuzz get coverage feedback
#                                            from the readers they call (scripts/fuzz.sh)
set(PROSTASIM_SANITIZE "" CACHE STRING
    "Comma-separated -fsanitize= list for the whole tree (e.g. address,undefined); empty = none")
option(PROSTASIM_FUZZ "Build the libFuzzer targets of tests/fuzz (needs clang)" OFF)

set(prostasim_sanitizers "${PROSTASIM_SANITIZE}")
if(PROSTASIM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PROSTASIM_FUZZ=ON needs clang (-DCMAKE_CXX_COMPILER=clang++-14 "
                        "-DCMAKE_C_COMPILER=clang-14); scripts/fuzz.sh sets it up")
  endif()
  if(prostasim_sanitizers STREQUAL "")
    set(prostasim_sanitizers "address,undefined")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(NOT prostasim_sanitizers STREQUAL "")
  # Why no-recover: a UBSan report must fail the test that triggered it, not scroll past.
  add_compile_options(-fsanitize=${prostasim_sanitizers} -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=${prostasim_sanitizers} -fno-sanitize-recover=all)
  message(STATUS "ProstaSim: sanitizers ${prostasim_sanitizers}")
endif()
