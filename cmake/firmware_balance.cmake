# The balancing firmware (firmware_balance/), built with Debian's avr-gcc and
# Arduino core through Arduino.mk, as the logging firmware is. The sketch is
# staged in the build tree with the shared C files from src/serial/ (the one
# source; firmware_balance/ links to them for Arduino IDE users). The build
# refuses a gains header
# that `boram gains BORAM_BALANCE_PARAMS --check` finds stale.
#
# Targets: firmware_balance_atmega168 (the robot's) and
# firmware_balance_scenario_atmega168 (balances from the first step and makes
# the paper's section 10 reference step itself, for simavr). Exports
# BORAM_FIRMWARE_BALANCE_ELF and BORAM_FIRMWARE_BALANCE_SCENARIO_ELF.
find_program(BORAM_AVR_GCC avr-gcc)
find_program(BORAM_AVR_SIZE avr-size)
set(BORAM_ARDUINO_MK /usr/share/arduino/Arduino.mk CACHE FILEPATH "Arduino.mk of arduino-mk")
set(BORAM_ARDUINO_DIR /usr/share/arduino CACHE PATH "Arduino core (arduino-core-avr)")
set(BORAM_BALANCE_PARAMS
    "${PROJECT_SOURCE_DIR}/datasets/boram-paper/robot.toml;${PROJECT_SOURCE_DIR}/datasets/boram-paper/filter.toml"
    CACHE STRING "Parameter files the committed gains header must be current for (;-separated)")
set(BORAM_BALANCE_HEADER ${PROJECT_SOURCE_DIR}/firmware_balance/boram_gains.h
    CACHE FILEPATH "The gains header the balancing firmware includes")

if(NOT BORAM_AVR_GCC OR NOT BORAM_AVR_SIZE OR NOT EXISTS ${BORAM_ARDUINO_MK}
   OR NOT EXISTS ${BORAM_ARDUINO_DIR}/hardware/arduino/avr/cores/arduino)
  message(STATUS "firmware_balance: AVR toolchain or Arduino core not found, not built")
  return()
endif()
if(NOT EXISTS ${PROJECT_SOURCE_DIR}/src/serial/boram_protocol.c)
  message(STATUS "firmware_balance: src/serial/boram_protocol.c (the logger's protocol) missing, not built")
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
    ${PROJECT_SOURCE_DIR}/src/serial/boram_board.h)

# boram_balance_firmware(NAME EXTRA_CPPFLAGS) adds target NAME building
# ${build}/firmware/NAME/obj/firmware_balance.elf for the ATmega168.
function(boram_balance_firmware name extra_cppflags)
  set(dir ${CMAKE_BINARY_DIR}/firmware/${name})
  set(elf ${dir}/obj/firmware_balance.elf)
  # -DDECIMAL_DIG=17: Debian's avr-gcc 5.4 lacks it for the core's WString.cpp.
  set(makefile "ARDUINO_DIR = ${BORAM_ARDUINO_DIR}\n"
               "BOARD_TAG = diecimila\nBOARD_SUB = atmega168\n"
               "TARGET = firmware_balance\nOBJDIR = obj\nARDUINO_LIBS =\n"
               "CPPFLAGS += -DDECIMAL_DIG=17 -DBORAM_BAUD=250000UL ${extra_cppflags}\n"
               "CFLAGS += -Wextra -std=gnu99\n"
               "include ${BORAM_ARDUINO_MK}\n")
  file(MAKE_DIRECTORY ${dir})
  file(WRITE ${dir}/Makefile.in ${makefile})
  configure_file(${dir}/Makefile.in ${dir}/Makefile COPYONLY)
  # Budgets: 2 KiB of the 16 KiB flash hold the boot loader; of the 1 KiB of
  # RAM, 256 bytes are left for the stack.
  add_custom_command(
    OUTPUT ${elf}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${BORAM_BALANCE_SOURCES} ${dir}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${BORAM_BALANCE_HEADER} ${dir}/boram_gains.h
    COMMAND ${PROJECT_SOURCE_DIR}/scripts/firmware-balance-build.sh ${dir} firmware_balance 14336
            768 $<TARGET_FILE:boram> ${BORAM_BALANCE_HEADER} ${BORAM_BALANCE_PARAMS}
    DEPENDS ${BORAM_BALANCE_SOURCES} ${BORAM_BALANCE_HEADER} ${BORAM_BALANCE_PARAMS}
            ${dir}/Makefile boram
    COMMENT "firmware ${name}: ATmega168 (Arduino.mk)"
    VERBATIM)
  add_custom_target(${name} ALL DEPENDS ${elf})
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
