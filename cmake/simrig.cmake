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
# The Arduino core's boot loaders, for boram-simrig --bootloader. The Uno's and
# the Nano's optiboot is built here from the core's optiboot.c: the core's
# optiboot_atmega328.hex, which Debian built with its avr-gcc 5.4 and the
# Makefile's flags, is 532 bytes and overflows the 512-byte boot section (its
# last 20 bytes past the end of flash, its version word over its own code).
# Three more -fno-* flags bring it to 512 bytes; the version word (read only
# by a programmer showing it) is left out, as it has no room.
set(BORAM_BOOTLOADERS_DIR ${BORAM_ARDUINO_DIR}/hardware/arduino/avr/bootloaders)
set(BORAM_OPTIBOOT_328_HEX ${CMAKE_BINARY_DIR}/bootloaders/optiboot_atmega328.hex)
find_program(BORAM_AVR_OBJCOPY avr-objcopy)
add_custom_command(
  OUTPUT ${BORAM_OPTIBOOT_328_HEX}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/bootloaders
  COMMAND
    ${BORAM_AVR_GCC} -g -Wall -Os -fno-inline-small-functions -fno-split-wide-types -mshort-calls
    -fno-tree-scev-cprop -fno-jump-tables -fno-tree-loop-optimize -fno-move-loop-invariants
    -mmcu=atmega328p -DF_CPU=16000000L -DLED_START_FLASHES=3 -DBAUD_RATE=115200
    -Wl,--section-start=.text=0x7e00 -Wl,--relax -Wl,--gc-sections -nostartfiles -nostdlib
    -o ${CMAKE_BINARY_DIR}/bootloaders/optiboot_atmega328.elf
    ${BORAM_BOOTLOADERS_DIR}/optiboot/optiboot.c
  COMMAND ${BORAM_AVR_OBJCOPY} -j .text -j .data -O ihex
          ${CMAKE_BINARY_DIR}/bootloaders/optiboot_atmega328.elf ${BORAM_OPTIBOOT_328_HEX}
  DEPENDS ${BORAM_BOOTLOADERS_DIR}/optiboot/optiboot.c
  COMMENT "optiboot for the ATmega328P (the Uno's and the Nano's boot loader)"
  VERBATIM)
add_custom_target(boram_optiboot_atmega328 DEPENDS ${BORAM_OPTIBOOT_328_HEX})
target_compile_definitions(
  boram_simrig_core PUBLIC BORAM_ARDUINO_BOOTLOADERS_DIR="${BORAM_BOOTLOADERS_DIR}"
                           BORAM_OPTIBOOT_328_HEX="${BORAM_OPTIBOOT_328_HEX}")

add_executable(boram-simrig ${PROJECT_SOURCE_DIR}/src/simrig/main.cpp)
target_link_libraries(boram-simrig PRIVATE boram_simrig_core CLI11::CLI11)
target_compile_options(boram-simrig PRIVATE ${BORAM_WARNINGS})
add_dependencies(boram-simrig boram_optiboot_atmega328)
