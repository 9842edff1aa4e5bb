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
file(GLOB BORAM_CORE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/core/*.cpp)
file(GLOB BORAM_IO_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/io/*.cpp)
file(GLOB BORAM_SERIAL_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/serial/*.c)
file(GLOB BORAM_WORKFLOW_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/workflow/*.cpp)
file(GLOB BORAM_CLI_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/cli/*.cpp)

# Pure computation: no files, no printing (docs/architecture.md).
add_library(boram_core STATIC ${BORAM_CORE_SOURCES})
target_include_directories(boram_core PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(boram_core PUBLIC Eigen3::Eigen Ceres::ceres fmt::fmt)
target_compile_options(boram_core PRIVATE ${BORAM_WARNINGS})

# Files, formats, headers, figures.
add_library(boram_io STATIC ${BORAM_IO_SOURCES})
target_include_directories(boram_io PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(boram_io PUBLIC boram_core fmt::fmt tomlplusplus::tomlplusplus
                      nlohmann_json::nlohmann_json)
target_compile_options(boram_io PRIVATE ${BORAM_WARNINGS})
target_compile_definitions(boram_io PUBLIC BORAM_VERSION="${PROJECT_VERSION}")
# SHA-256 of the report's inputs (src/io/sha256.cpp): nettle.
find_package(PkgConfig REQUIRED)
pkg_check_modules(NETTLE REQUIRED IMPORTED_TARGET nettle)
target_link_libraries(boram_io PUBLIC PkgConfig::NETTLE)

# The plain C the firmwares share with the host (protocol, servo loop,
# attitude filter, balancing step). The core links it: the host replays logs
# through the very filter and controller the AVR runs. C99 with the
# project's full warnings; C99 also keeps GCC from contracting a multiply and
# an add into one fused operation, so the host computes what the AVR computes.
add_library(boram_serial STATIC ${BORAM_SERIAL_SOURCES})
target_include_directories(boram_serial PUBLIC ${PROJECT_SOURCE_DIR}/src)
set_target_properties(boram_serial PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(boram_serial PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                       -Wdouble-promotion $<$<BOOL:${BORAM_WERROR}>:-Werror>)
target_link_libraries(boram_core PUBLIC boram_serial)
# The serial port (src/io/serial_port.cpp) is libserialport's.
pkg_check_modules(SERIALPORT REQUIRED IMPORTED_TARGET libserialport)
target_link_libraries(boram_io PUBLIC PkgConfig::SERIALPORT)

# The analyses a command runs (read the log, choose the wheel, fit,
# summarise), each behind one function with its defaults, shared by the
# commands and the report (docs/architecture.md).
add_library(boram_workflow STATIC ${BORAM_WORKFLOW_SOURCES})
target_include_directories(boram_workflow PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(boram_workflow PUBLIC boram_io boram_core)
target_compile_options(boram_workflow PRIVATE ${BORAM_WARNINGS})

add_executable(boram ${BORAM_CLI_SOURCES})
target_link_libraries(boram PRIVATE boram_workflow boram_io CLI11::CLI11)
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
