# The stage contract (exit codes, atomic outputs, progress, JSON reports, hashing).
# The driver `prostasim` lives here too and links nothing above this library.
file(GLOB PIPELINE_SOURCES CONFIGURE_DEPENDS src/*.cpp)
list(FILTER PIPELINE_SOURCES EXCLUDE REGEX "/driver_main\\.cpp$")
add_library(prostasim_pipeline ${PIPELINE_SOURCES})
target_include_directories(prostasim_pipeline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(prostasim_pipeline PUBLIC nlohmann_json::nlohmann_json fmt::fmt
  PRIVATE OpenSSL::Crypto Threads::Threads)
target_compile_definitions(prostasim_pipeline PUBLIC PROSTASIM_VERSION="${PROJECT_VERSION}")
# The source tree's folders are compiled into stage.cpp alone (data_dir(), scripts_dir()): as
# definitions of every file they would make each object depend on where the clone lives, and a
# clone elsewhere would miss ccache for the whole build.
set_source_files_properties(src/stage.cpp PROPERTIES COMPILE_DEFINITIONS
  "PROSTASIM_DATA_DIR=\"${PROSTASIM_DATA_DIR}\";PROSTASIM_SCRIPTS_DIR=\"${CMAKE_SOURCE_DIR}/scripts\"")

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/driver_main.cpp)
  file(GLOB DRIVER_SOURCES CONFIGURE_DEPENDS driver/*.cpp)
  add_executable(prostasim src/driver_main.cpp ${DRIVER_SOURCES})
  target_include_directories(prostasim PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/driver)
  target_link_libraries(prostasim PRIVATE prostasim_pipeline CLI11::CLI11 Threads::Threads OpenSSL::Crypto)
endif()
