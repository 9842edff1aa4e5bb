# The attitude filter and the balancing controller (src/serial/boram_kalman.c,
# src/serial/boram_balance.c) are plain C shared with the balancing firmware;
# the host's analysis in src/core (imu_kalman.cpp) replays logs through the
# filter, so the core links the serial library. Both files, the logger's
# protocol (src/serial/boram_protocol.c), the frame layer both message sets
# use (src/serial/boram_frame.c) and the servo loop (src/serial/boram_servo.c), get the project's full warnings, as C99 (which also keeps GCC from contracting a
# multiply and an add into one fused operation: the host computes what the
# AVR computes).
target_link_libraries(boram_core PUBLIC boram_serial)
set(BORAM_SHARED_C_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wdouble-promotion)
if(BORAM_WERROR)
  list(APPEND BORAM_SHARED_C_WARNINGS -Werror)
endif()
string(REPLACE ";" " " BORAM_SHARED_C_WARNINGS "${BORAM_SHARED_C_WARNINGS}")
set_source_files_properties(
  ${PROJECT_SOURCE_DIR}/src/serial/boram_kalman.c ${PROJECT_SOURCE_DIR}/src/serial/boram_balance.c
  ${PROJECT_SOURCE_DIR}/src/serial/boram_protocol.c ${PROJECT_SOURCE_DIR}/src/serial/boram_servo.c
  ${PROJECT_SOURCE_DIR}/src/serial/boram_frame.c
  PROPERTIES COMPILE_FLAGS "-std=c99 ${BORAM_SHARED_C_WARNINGS}")
