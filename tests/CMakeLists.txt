include(GoogleTest)

# Unit tests: one executable, one file per module under test.
file(GLOB BORAM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(boram_tests ${BORAM_TEST_SOURCES})
# expat parses the figures' SVG and the report's XHTML (tests/svg_check.hpp).
find_package(EXPAT REQUIRED)
target_link_libraries(boram_tests PRIVATE boram_workflow boram_link boram_test_fixtures
                      nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main EXPAT::EXPAT)
target_compile_options(boram_tests PRIVATE ${BORAM_WARNINGS})
target_precompile_headers(boram_tests PRIVATE <gtest/gtest.h> <nlohmann/json.hpp> <Eigen/Dense>)
# Unity build in batches of eight files (half the compile time of one file
# each); every test file's helpers live in a namespace named after the file
# (plant_test, ...), so batched files cannot clash.
set_target_properties(boram_tests PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 8)
if(BORAM_SANITIZE)
  # GCC 12 at -O1 with the sanitizers reports std::regex internals as maybe
  # uninitialised (a false positive); the release build keeps the warning.
  target_compile_options(boram_tests PRIVATE -Wno-maybe-uninitialized)
endif()
target_compile_definitions(
  boram_tests PRIVATE BORAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                      BORAM_EXE="$<TARGET_FILE:boram>")
add_dependencies(boram_tests boram)
# The simulated board: the rig and both firmwares, built by cmake/simrig.cmake,
# cmake/firmware.cmake and cmake/firmware_balance.cmake. The tests that run
# them compile only with BORAM_HAVE_SIMULATED_BOARD; without it
# SimulatedBoard.IsBuilt reports them skipped (and the test command,
# configured with BORAM_REQUIRE_SIMULATED_BOARD, refuses to build at all).
if(TARGET boram-simrig AND TARGET firmware_logger_atmega168 AND TARGET firmware_balance_atmega168
   AND TARGET firmware_balance_scenario_atmega168 AND TARGET firmware_logger_atmega328p
   AND TARGET firmware_balance_scenario_atmega328p AND TARGET firmware_logger_tb6612_atmega328p
   AND TARGET firmware_balance_scenario_tb6612_atmega328p)
  target_link_libraries(boram_tests PRIVATE boram_simrig_core)
  target_compile_definitions(
    boram_tests
    PRIVATE BORAM_HAVE_SIMULATED_BOARD=1 BORAM_SIMRIG_EXE="$<TARGET_FILE:boram-simrig>"
            BORAM_FIRMWARE_LOGGER_ELF="${BORAM_FIRMWARE_LOGGER_ELF}"
            BORAM_FIRMWARE_BALANCE_ELF="${BORAM_FIRMWARE_BALANCE_ELF}"
            BORAM_FIRMWARE_BALANCE_SCENARIO_ELF="${BORAM_FIRMWARE_BALANCE_SCENARIO_ELF}"
            BORAM_FIRMWARE_LOGGER_328P_ELF="${BORAM_FIRMWARE_LOGGER_328P_ELF}"
            BORAM_FIRMWARE_BALANCE_SCENARIO_328P_ELF="${BORAM_FIRMWARE_BALANCE_SCENARIO_328P_ELF}"
            BORAM_FIRMWARE_LOGGER_TB6612_ELF="${BORAM_FIRMWARE_LOGGER_TB6612_ELF}"
            BORAM_FIRMWARE_BALANCE_SCENARIO_TB6612_ELF="${BORAM_FIRMWARE_BALANCE_SCENARIO_TB6612_ELF}"
            BORAM_FIRMWARE_LOGGER_MPU6050_ELF="${BORAM_FIRMWARE_LOGGER_MPU6050_ELF}"
            BORAM_FIRMWARE_BALANCE_SCENARIO_MPU6050_ELF="${BORAM_FIRMWARE_BALANCE_SCENARIO_MPU6050_ELF}"
            BORAM_FIRMWARE_LOGGER_TB6612_MPU6050_ELF="${BORAM_FIRMWARE_LOGGER_TB6612_MPU6050_ELF}"
            BORAM_FIRMWARE_BALANCE_SCENARIO_TB6612_MPU6050_ELF="${BORAM_FIRMWARE_BALANCE_SCENARIO_TB6612_MPU6050_ELF}")
  add_dependencies(boram_tests boram-simrig firmware_logger_atmega168 firmware_balance_atmega168
                   firmware_balance_scenario_atmega168 firmware_logger_atmega328p
                   firmware_balance_scenario_atmega328p firmware_logger_tb6612_atmega328p
                   firmware_balance_scenario_tb6612_atmega328p firmware_logger_atmega328p_mpu6050
                   firmware_balance_scenario_atmega328p_mpu6050
                   firmware_logger_tb6612_atmega328p_mpu6050
                   firmware_balance_scenario_tb6612_atmega328p_mpu6050)
else()
  message(STATUS "tests: no simulated board (simavr or the AVR toolchain is missing): the firmware "
                 "and rig tests are left out, SimulatedBoard.IsBuilt says so")
endif()
# The sanitizer build runs the same tests several times slower (the
# interrupted-write test kills a fit at each of its system calls): a longer
# per-test limit there.
if(BORAM_SANITIZE)
  set(BORAM_TEST_TIMEOUT_S 900)
else()
  set(BORAM_TEST_TIMEOUT_S 300)
endif()
gtest_discover_tests(boram_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${BORAM_TEST_TIMEOUT_S})

# The soak (capture_soak.cpp, docs/reliability.md): half an hour of firmware
# time at most, so an executable and a CTest test of its own, in the release
# build only (not under the sanitizers). BORAM_SOAK_MINUTES sets its length.
if(NOT BORAM_SANITIZE AND TARGET boram-simrig AND TARGET firmware_logger_atmega168)
  add_executable(boram_soak ${CMAKE_CURRENT_SOURCE_DIR}/capture_soak.cpp)
  target_link_libraries(boram_soak PRIVATE boram_link boram_present GTest::gtest GTest::gtest_main)
  target_compile_options(boram_soak PRIVATE ${BORAM_WARNINGS})
  target_compile_definitions(
    boram_soak PRIVATE BORAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}" BORAM_EXE="$<TARGET_FILE:boram>"
                       BORAM_SIMRIG_EXE="$<TARGET_FILE:boram-simrig>"
                       BORAM_FIRMWARE_LOGGER_ELF="${BORAM_FIRMWARE_LOGGER_ELF}")
  add_dependencies(boram_soak boram boram-simrig firmware_logger_atmega168)
  add_test(NAME capture_soak COMMAND boram_soak)
  # COST: started first, so that the rest of the suite runs beside it.
  set_tests_properties(capture_soak PROPERTIES TIMEOUT 3600 COST 10000)
endif()
