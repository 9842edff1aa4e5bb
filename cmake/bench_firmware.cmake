# boram-bench-firmware (bench/firmware/firmware_bench.cpp, apart from boram_bench): the logging firmware's
# sustainable sample rate per baud rate, in simavr. Needs the firmware and
# simrig parts. Run: cmake --build build --target bench-firmware
if(BORAM_SANITIZE OR NOT TARGET boram_simrig_core OR NOT TARGET firmware_logger_atmega168)
  return()
endif()
add_executable(boram-bench-firmware ${PROJECT_SOURCE_DIR}/bench/firmware/firmware_bench.cpp)
target_link_libraries(boram-bench-firmware PRIVATE boram_simrig_core)
target_compile_options(boram-bench-firmware PRIVATE ${BORAM_WARNINGS})
set(_fw ${CMAKE_BINARY_DIR}/firmware)
add_custom_target(
  bench-firmware
  COMMAND boram-bench-firmware ${_fw}/firmware_logger_atmega168_115200/obj/firmware_logger.elf
          ${_fw}/firmware_logger_atmega168/obj/firmware_logger.elf
          ${_fw}/firmware_logger_atmega168_1000000/obj/firmware_logger.elf
  DEPENDS boram-bench-firmware firmware_logger_atmega168 firmware_logger_atmega168_115200
          firmware_logger_atmega168_1000000
  USES_TERMINAL)
# boram-bench-balance (bench/firmware/balance_bench.cpp): the balancing
# firmware through the section 10 scenario over noise seeds.
if(TARGET firmware_balance_scenario_atmega168)
  add_executable(boram-bench-balance ${PROJECT_SOURCE_DIR}/bench/firmware/balance_bench.cpp)
  target_link_libraries(boram-bench-balance PRIVATE boram_simrig_core boram_link)
  target_compile_options(boram-bench-balance PRIVATE ${BORAM_WARNINGS})
  add_custom_target(
    bench-balance
    COMMAND boram-bench-balance
            ${_fw}/firmware_balance_scenario_atmega168/obj/firmware_balance.elf
            ${PROJECT_SOURCE_DIR}/datasets/boram-paper/robot.toml
            ${PROJECT_SOURCE_DIR}/datasets/boram-paper/imu-noise.toml
    DEPENDS boram-bench-balance firmware_balance_scenario_atmega168
    USES_TERMINAL)
endif()
