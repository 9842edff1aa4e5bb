# The logging firmware (firmware_logger/), built with Debian's avr-gcc and
# Arduino core through Arduino.mk when the AVR toolchain is present. The sketch
# is staged in the build tree with the protocol files, the servo loop and the
# board from src/onboard/ (the one source; firmware_logger/ links to them for
# Arduino IDE users, checked by tests/firmware_sources_test.cpp).
#
# Sets BORAM_FIRMWARE_LOGGER_ELF (ATmega168, 250000 baud),
# BORAM_FIRMWARE_LOGGER_328P_ELF (ATmega328P) and
# BORAM_FIRMWARE_LOGGER_TB6612_ELF (ATmega328P, the Uno's TB6612FNG wiring)
# for tests/.
if(NOT BORAM_ARDUINO_FOUND)  # cmake/arduino.cmake
  message(STATUS "firmware: AVR toolchain or Arduino core not found, firmware not built")
  return()
endif()

set(BORAM_FIRMWARE_SOURCES
    ${PROJECT_SOURCE_DIR}/firmware_logger/firmware_logger.ino
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_protocol.c
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_protocol.h
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_frame.c
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_frame.h
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_servo.c
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_servo.h
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_board.h
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_wiring.h
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_mpu6050.h
    ${PROJECT_SOURCE_DIR}/src/onboard/boram_mpu6050_setup.h)

# boram_logger_firmware(NAME MCU BAUD [EXTRA_CPPFLAGS]), within MCU's budgets
# of src/formats/boards.def
# adds target NAME building ${build}/firmware/NAME/obj/firmware_logger.elf;
# EXTRA_CPPFLAGS e.g. -DBORAM_WIRING_TB6612 (src/onboard/boram_wiring.h).
function(boram_logger_firmware name mcu baud)
  boram_arduino_sketch(${name} firmware_logger ${mcu} "-DBORAM_BAUD=${baud}UL ${ARGN}"
                       SOURCES ${BORAM_FIRMWARE_SOURCES})
  set_property(GLOBAL APPEND PROPERTY BORAM_FIRMWARE_TARGETS ${name})
endfunction()

boram_logger_firmware(firmware_logger_atmega168 atmega168 250000)
boram_logger_firmware(firmware_logger_atmega328p atmega328p 250000)
set(BORAM_FIRMWARE_LOGGER_ELF ${CMAKE_BINARY_DIR}/firmware/firmware_logger_atmega168/obj/firmware_logger.elf)
set(BORAM_FIRMWARE_LOGGER_328P_ELF
    ${CMAKE_BINARY_DIR}/firmware/firmware_logger_atmega328p/obj/firmware_logger.elf)
# The Uno with a TB6612FNG (src/onboard/boram_wiring.h).
boram_logger_firmware(firmware_logger_tb6612_atmega328p atmega328p 250000
                      -DBORAM_WIRING_TB6612)
set(BORAM_FIRMWARE_LOGGER_TB6612_ELF
    ${CMAKE_BINARY_DIR}/firmware/firmware_logger_tb6612_atmega328p/obj/firmware_logger.elf)
# The baud-rate variants the benchmark runs.
boram_logger_firmware(firmware_logger_atmega168_115200 atmega168 115200)
boram_logger_firmware(firmware_logger_atmega168_1000000 atmega168 1000000)

# The baud-rate variants are for the benchmark only (bench-firmware builds them).
set_target_properties(firmware_logger_atmega168_115200 firmware_logger_atmega168_1000000
                      PROPERTIES EXCLUDE_FROM_ALL TRUE)

# The MPU-6050 option (src/onboard/boram_mpu6050.h, docs/firmware.md): the
# logger reading an MPU-6050 over I2C instead of the analog IMU, on the Uno's
# ATmega328P at 250000 baud, as the other logger builds. Sets
# BORAM_FIRMWARE_LOGGER_MPU6050_ELF for tests/.
boram_logger_firmware(firmware_logger_atmega328p_mpu6050 atmega328p 250000
                      -DBORAM_IMU_MPU6050)
set(BORAM_FIRMWARE_LOGGER_MPU6050_ELF
    ${CMAKE_BINARY_DIR}/firmware/firmware_logger_atmega328p_mpu6050/obj/firmware_logger.elf)
# The build most robots have today: an Uno with a TB6612FNG and an MPU-6050
# (docs/hardware.md). Sets BORAM_FIRMWARE_LOGGER_TB6612_MPU6050_ELF.
boram_logger_firmware(firmware_logger_tb6612_atmega328p_mpu6050 atmega328p 250000
                      "-DBORAM_IMU_MPU6050 -DBORAM_WIRING_TB6612")
set(BORAM_FIRMWARE_LOGGER_TB6612_MPU6050_ELF
    ${CMAKE_BINARY_DIR}/firmware/firmware_logger_tb6612_atmega328p_mpu6050/obj/firmware_logger.elf)
