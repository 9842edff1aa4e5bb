# The balancing firmware (firmware_balance/), built with Debian's avr-gcc and
# Arduino core through Arduino.mk, as the logging firmware is. The sketch is
# staged in the build tree with the shared C files from src/serial/ (the one
# source; firmware_balance/ links to them for Arduino IDE users). The build
# refuses a gains header that `boram gains BORAM_BALANCE_PARAMS --check` finds
# stale.
#
# Targets: firmware_balance_atmega168 (the robot's) and
# firmware_balance_scenario_atmega168 (balances from the first step and makes
# the paper's section 10 reference step itself, for simavr). Exports
# BORAM_FIRMWARE_BALANCE_ELF and BORAM_FIRMWARE_BALANCE_SCENARIO_ELF.
set(BORAM_BALANCE_PARAMS
    "${PROJECT_SOURCE_DIR}/datasets/boram-paper/robot.toml;${PROJECT_SOURCE_DIR}/datasets/boram-paper/filter.toml"
    CACHE STRING "Parameter files the committed gains header must be current for (;-separated)")
set(BORAM_BALANCE_HEADER ${PROJECT_SOURCE_DIR}/firmware_balance/boram_gains.h
    CACHE FILEPATH "The gains header the balancing firmware includes")

if(NOT BORAM_ARDUINO_FOUND)  # cmake/arduino.cmake
  message(STATUS "firmware_balance: AVR toolchain or Arduino core not found, not built")
  return()
endif()

set(BORAM_BALANCE_SOURCES
    ${PROJECT_SOURCE_DIR}/firmware_balance/firmware_balance.ino
    ${PROJECT_SOURCE_DIR}/src/serial/boram_kalman.c
    ${PROJECT_SOURCE_DIR}/src/serial/boram_kalman.h
    ${PROJECT_SOURCE_DIR}/src/serial/boram_balance.c
    ${PROJECT_SOURCE_DIR}/src/serial/boram_balance.h
    ${PROJECT_SOURCE_DIR}/src/serial/boram_protocol.c
    ${PROJECT_SOURCE_DIR}/src/serial/boram_protocol.h
    ${PROJECT_SOURCE_DIR}/src/serial/boram_frame.c
    ${PROJECT_SOURCE_DIR}/src/serial/boram_frame.h
    ${PROJECT_SOURCE_DIR}/src/serial/boram_board.h)

# boram_balance_firmware(NAME EXTRA_CPPFLAGS) adds target NAME building
# ${build}/firmware/NAME/obj/firmware_balance.elf for the ATmega168. Budgets:
# 2 KiB of the 16 KiB flash hold the boot loader; of the 1 KiB of RAM, 256
# bytes are left for the stack.
function(boram_balance_firmware name extra_cppflags)
  boram_arduino_sketch(
    ${name} firmware_balance diecimila atmega168 atmega168
    "-DBORAM_BAUD=250000UL ${extra_cppflags}" 14336 768
    SOURCES ${BORAM_BALANCE_SOURCES}
    DEPENDS ${BORAM_BALANCE_HEADER} ${BORAM_BALANCE_PARAMS} boram
    CHECK $<TARGET_FILE:boram> ${BORAM_BALANCE_HEADER} ${BORAM_BALANCE_PARAMS})
endfunction()

boram_balance_firmware(firmware_balance_atmega168 "")
boram_balance_firmware(
  firmware_balance_scenario_atmega168
  "-DBORAM_SCENARIO -DBORAM_ARM_TIME_S=0.0f -DBORAM_REFERENCE_STEP_M=0.2f -DBORAM_REFERENCE_STEP_S=1.0f")
set(BORAM_FIRMWARE_BALANCE_ELF
    ${CMAKE_BINARY_DIR}/firmware/firmware_balance_atmega168/obj/firmware_balance.elf)
set(BORAM_FIRMWARE_BALANCE_SCENARIO_ELF
    ${CMAKE_BINARY_DIR}/firmware/firmware_balance_scenario_atmega168/obj/firmware_balance.elf)

function(boram_firmware_balance_wire_tests)
  if(TARGET boram_tests)
    target_compile_definitions(
      boram_tests PRIVATE BORAM_FIRMWARE_BALANCE_ELF="${BORAM_FIRMWARE_BALANCE_ELF}"
                          BORAM_FIRMWARE_BALANCE_SCENARIO_ELF="${BORAM_FIRMWARE_BALANCE_SCENARIO_ELF}")
    add_dependencies(boram_tests firmware_balance_atmega168 firmware_balance_scenario_atmega168)
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL boram_firmware_balance_wire_tests)
