cmake_minimum_required(VERSION 3.18)
project(boram VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(BORAM_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)
option(BORAM_WERROR "Treat warnings as errors" OFF)
# Without the AVR toolchain, the Arduino core or simavr the firmware, the rig
# and the tests that need them are left out; the test command (scripts/test.sh)
# sets this so that a missing part fails the build instead of shrinking the
# suite.
option(BORAM_REQUIRE_SIMULATED_BOARD
       "Fail when the AVR toolchain, the Arduino core or simavr is missing" OFF)

set(BORAM_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
if(BORAM_WERROR)
  list(APPEND BORAM_WARNINGS -Werror)
endif()
if(BORAM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(GTest REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

# Source lists are globbed per folder so that adding a module is adding a file.
foreach(folder onboard core formats present link workflow cli)
  string(TOUPPER ${folder} FOLDER)
  file(GLOB BORAM_${FOLDER}_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/${folder}/*.cpp
       ${PROJECT_SOURCE_DIR}/src/${folder}/*.c)
endforeach()
find_package(PkgConfig REQUIRED)

# The plain C the firmwares share with the host (protocol, servo loop,
# attitude filter, balancing step, the board). The core links it: the host
# replays logs through the very filter and controller the AVR runs. C99 with
# the project's full warnings; C99 also keeps GCC from contracting a multiply
# and an add into one fused operation, so the host computes what the AVR
# computes.
add_library(boram_onboard STATIC ${BORAM_ONBOARD_SOURCES})
target_include_directories(boram_onboard PUBLIC ${PROJECT_SOURCE_DIR}/src)
set_target_properties(boram_onboard PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(boram_onboard PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                       -Wdouble-promotion $<$<BOOL:${BORAM_WERROR}>:-Werror>)

# Pure computation: no files, no printing (docs/architecture.md).
add_library(boram_core STATIC ${BORAM_CORE_SOURCES})
target_include_directories(boram_core PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(boram_core PUBLIC boram_onboard Eigen3::Eigen Ceres::ceres fmt::fmt)
target_compile_options(boram_core PRIVATE ${BORAM_WARNINGS})

# The file formats: logs, parameter files, experiments, scenarios, headers,
# traces, atomic writes, hashes (SHA-256 through nettle), the output check.
add_library(boram_formats STATIC ${BORAM_FORMATS_SOURCES})
target_include_directories(boram_formats PUBLIC ${PROJECT_SOURCE_DIR}/src)
pkg_check_modules(NETTLE REQUIRED IMPORTED_TARGET nettle)
# libelf reads a firmware ELF's device note and flash extent (formats/elf_device).
pkg_check_modules(LIBELF REQUIRED IMPORTED_TARGET libelf)
target_link_libraries(boram_formats PUBLIC boram_core fmt::fmt tomlplusplus::tomlplusplus
                      PkgConfig::NETTLE PkgConfig::LIBELF)
target_compile_options(boram_formats PRIVATE ${BORAM_WARNINGS})
target_compile_definitions(boram_formats PUBLIC BORAM_VERSION="${PROJECT_VERSION}")

# Presentation: figures (gnuplot, through subprocess), the report page.
add_library(boram_present STATIC ${BORAM_PRESENT_SOURCES})
target_include_directories(boram_present PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(boram_present PUBLIC boram_formats)
target_compile_options(boram_present PRIVATE ${BORAM_WARNINGS})

# The device link: the serial port (libserialport), capture, gains upload.
add_library(boram_link STATIC ${BORAM_LINK_SOURCES})
target_include_directories(boram_link PUBLIC ${PROJECT_SOURCE_DIR}/src)
pkg_check_modules(SERIALPORT REQUIRED IMPORTED_TARGET libserialport)
target_link_libraries(boram_link PUBLIC boram_formats PkgConfig::SERIALPORT)
target_compile_options(boram_link PRIVATE ${BORAM_WARNINGS})

# Fixtures that write ideal closed-form runs as logs, for the tests and the
# benchmarks (tests/fixtures/).
file(GLOB BORAM_FIXTURE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/fixtures/*.cpp)
add_library(boram_test_fixtures STATIC ${BORAM_FIXTURE_SOURCES})
target_include_directories(boram_test_fixtures PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(boram_test_fixtures PUBLIC boram_formats)
target_compile_options(boram_test_fixtures PRIVATE ${BORAM_WARNINGS})

# The analyses a command runs (read the log, choose the wheel, fit,
# summarise), each behind one function with its defaults, shared by the
# commands and the report (docs/architecture.md).
add_library(boram_workflow STATIC ${BORAM_WORKFLOW_SOURCES})
target_include_directories(boram_workflow PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(boram_workflow PUBLIC boram_present boram_formats boram_core)
target_compile_options(boram_workflow PRIVATE ${BORAM_WARNINGS})

add_executable(boram ${BORAM_CLI_SOURCES})
target_link_libraries(boram PRIVATE boram_workflow boram_link CLI11::CLI11
                      nlohmann_json::nlohmann_json)
target_compile_options(boram PRIVATE ${BORAM_WARNINGS})
# CLI11, fmt and nlohmann/json are heavy headers included by every subcommand.
target_precompile_headers(boram PRIVATE <CLI/CLI.hpp> <fmt/format.h> <nlohmann/json.hpp>
                          <Eigen/Dense>)
# Unity build: the subcommands' code generation is mostly the same CLI11, fmt
# and json templates, so compiling them in three batches instead of one file
# each saves two thirds of this target's time. Each subcommand's file-local
# names live in a namespace named after the file (fit_motor_cmd, ...) so
# that batched files cannot clash; paths.cpp keeps its anonymous namespace
# and compiles alone.
set_target_properties(boram PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 7)
set_source_files_properties(${PROJECT_SOURCE_DIR}/src/cli/paths.cpp
                            PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)

# The parts that need more than the host's libraries, in dependency order:
# the AVR toolchain, then the two firmwares built with it, then the simulated
# board that runs them, then the benchmarks (the firmware benchmark needs the
# last three) and the fuzz targets. Each leaves itself out, with a message,
# when what it needs is missing (BORAM_REQUIRE_SIMULATED_BOARD makes that an
# error); tests/ comes last and wires in what was built.
include(cmake/arduino.cmake)
include(cmake/firmware.cmake)
include(cmake/firmware_balance.cmake)
include(cmake/simrig.cmake)
include(cmake/bench.cmake)
include(cmake/bench_firmware.cmake)
include(cmake/fuzz.cmake)

enable_testing()
add_subdirectory(tests)
