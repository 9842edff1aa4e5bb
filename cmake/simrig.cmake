# boram-simrig (src/simrig/): the firmware ELF in simavr against the plant.
# Built when simavr is present; only the static libsimavr.a links (with
# -lelf -lz).
find_path(BORAM_SIMAVR_INCLUDE simavr/sim_avr.h)
find_library(BORAM_SIMAVR_STATIC NAMES libsimavr.a)
find_library(BORAM_ELF_LIBRARY NAMES elf)
find_package(ZLIB)
if(NOT BORAM_SIMAVR_INCLUDE OR NOT BORAM_SIMAVR_STATIC OR NOT BORAM_ELF_LIBRARY OR NOT ZLIB_FOUND)
  if(BORAM_REQUIRE_SIMULATED_BOARD)
    message(FATAL_ERROR
            "BORAM_REQUIRE_SIMULATED_BOARD: simavr (simavr/sim_avr.h, libsimavr.a), libelf or "
            "zlib is missing; scripts/setup.sh installs libsimavr-dev, libelf-dev and zlib1g-dev")
  endif()
  message(STATUS "simrig: simavr (libsimavr.a), libelf or zlib not found, boram-simrig not built")
  return()
endif()

file(GLOB BORAM_SIMRIG_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/simrig/*.cpp)
list(FILTER BORAM_SIMRIG_SOURCES EXCLUDE REGEX ".*/main\\.cpp$")
add_library(boram_simrig_core STATIC ${BORAM_SIMRIG_SOURCES})
target_include_directories(boram_simrig_core PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_include_directories(boram_simrig_core SYSTEM PRIVATE ${BORAM_SIMAVR_INCLUDE}
                           ${BORAM_SIMAVR_INCLUDE}/simavr)
target_link_libraries(boram_simrig_core PUBLIC boram_formats ${BORAM_SIMAVR_STATIC}
                      ${BORAM_ELF_LIBRARY} ZLIB::ZLIB)
target_compile_options(boram_simrig_core PRIVATE ${BORAM_WARNINGS})

add_executable(boram-simrig ${PROJECT_SOURCE_DIR}/src/simrig/main.cpp)
target_link_libraries(boram-simrig PRIVATE boram_simrig_core CLI11::CLI11)
target_compile_options(boram-simrig PRIVATE ${BORAM_WARNINGS})
