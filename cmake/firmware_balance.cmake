# The balancing firmware (firmware_balance/), built with Debian's avr-gcc and
# Arduino core through Arduino.mk, as the logging firmware is. The sketch is
# staged in the build tree with the shared C files from src/onboard/ (the one
# source; firmware_balance/ links to them for Arduino IDE users). The build
# refuses a gains header that `boram gains BORAM_BALANCE_PARAMS --check` finds
# stale.
#
# Targets: firmware_balance_atmega168 (the robot's) and
# firmware_balance_scenario_atmega168 and _atmega328p (balance from the first
# step and make the paper's section 10 reference step themselves, for
# simavr), and firmware_balance_scenario_tb6612_atmega328p (the same on the
# Uno's TB6612FNG wiring, src/onboard/boram_wiring.h). Sets
# BORAM_FIRMWARE_BALANCE_ELF, BORAM_FIRMWARE_BALANCE_SCENARIO_ELF,
# BORAM_FIRMWARE_BALANCE_SCENARIO_328P_ELF and
# BORAM_FIRMWARE_BALANCE_SCENARIO_TB6612_ELF for tests/.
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
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_kalman.c
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_kalman.h
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_balance.c
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_balance.h
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_protocol.c
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_protocol.h
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_frame.c
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_frame.h
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_board.h
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_wiring.h
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_mpu6050.h
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_mpu6050_setup.h)

# boram_balance_firmware(NAME MCU EXTRA_CPPFLAGS) adds target NAME building
# ${build}/firmware/NAME/obj/firmware_balance.elf for the ATmega168 (the
# Diecimila) or the ATmega328P (the Uno), within that MCU's budgets in
# src/formats/boards.def (scripts/build-balance-firmware.sh reads the same).
function(boram_balance_firmware name mcu extra_cppflags)
  boram_arduino_sketch(${name} firmware_balance ${mcu} "-DBORAM_BAUD=250000UL ${extra_cppflags}"
                       SOURCES ${BORAM_BALANCE_SOURCES}
                       DEPENDS ${BORAM_BALANCE_HEADER} ${BORAM_BALANCE_PARAMS} boram
                       CHECK $<TARGET_FILE:boram> ${BORAM_BALANCE_HEADER} ${BORAM_BALANCE_PARAMS})
endfunction()

set(BORAM_BALANCE_SCENARIO_FLAGS
    "-DBORAM_SCENARIO -DBORAM_ARM_TIME_S=0.0f -DBORAM_REFERENCE_STEP_M=0.2f -DBORAM_REFERENCE_STEP_S=1.0f")
boram_balance_firmware(firmware_balance_atmega168 atmega168 "")
boram_balance_firmware(firmware_balance_scenario_atmega168 atmega168 "${BORAM_BALANCE_SCENARIO_FLAGS}")
boram_balance_firmware(firmware_balance_scenario_atmega328p atmega328p "${BORAM_BALANCE_SCENARIO_FLAGS}")
set(BORAM_FIRMWARE_BALANCE_ELF
    ${CMAKE_BINARY_DIR}/firmware/firmware_balance_atmega168/obj/firmware_balance.elf)
set(BORAM_FIRMWARE_BALANCE_SCENARIO_ELF
    ${CMAKE_BINARY_DIR}/firmware/firmware_balance_scenario_atmega168/obj/firmware_balance.elf)
set(BORAM_FIRMWARE_BALANCE_SCENARIO_328P_ELF
    ${CMAKE_BINARY_DIR}/firmware/firmware_balance_scenario_atmega328p/obj/firmware_balance.elf)
boram_balance_firmware(firmware_balance_scenario_tb6612_atmega328p atmega328p
                       "${BORAM_BALANCE_SCENARIO_FLAGS} -DBORAM_WIRING_TB6612")
set(BORAM_FIRMWARE_BALANCE_SCENARIO_TB6612_ELF
    ${CMAKE_BINARY_DIR}/firmware/firmware_balance_scenario_tb6612_atmega328p/obj/firmware_balance.elf)

# The MPU-6050 option (src/onboard/boram_mpu6050.h, docs/firmware.md): the
# scenario firmware on the ATmega328P reading an MPU-6050 over I2C. Sets
# BORAM_FIRMWARE_BALANCE_SCENARIO_MPU6050_ELF for tests/.
boram_balance_firmware(firmware_balance_scenario_atmega328p_mpu6050 atmega328p
                       "${BORAM_BALANCE_SCENARIO_FLAGS} -DBORAM_IMU_MPU6050")
set(BORAM_FIRMWARE_BALANCE_SCENARIO_MPU6050_ELF
    ${CMAKE_BINARY_DIR}/firmware/firmware_balance_scenario_atmega328p_mpu6050/obj/firmware_balance.elf)
# The Uno with a TB6612FNG and an MPU-6050 (docs/hardware.md). Sets
# BORAM_FIRMWARE_BALANCE_SCENARIO_TB6612_MPU6050_ELF.
boram_balance_firmware(firmware_balance_scenario_tb6612_atmega328p_mpu6050 atmega328p
                       "${BORAM_BALANCE_SCENARIO_FLAGS} -DBORAM_IMU_MPU6050 -DBORAM_WIRING_TB6612")
set(BORAM_FIRMWARE_BALANCE_SCENARIO_TB6612_MPU6050_ELF
    ${CMAKE_BINARY_DIR}/firmware/firmware_balance_scenario_tb6612_atmega328p_mpu6050/obj/firmware_balance.elf)
