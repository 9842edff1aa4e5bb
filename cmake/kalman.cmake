# The attitude filter and the balancing controller (src/serial/boram_kalman.c,
# src/serial/boram_balance.c) are plain C shared with the balancing firmware;
# the host's analysis in src/core (imu_kalman.cpp) replays logs through the
# filter, so the core links the serial library. Both files get the project's
# full warnings, as C99.
target_link_libraries(boram_core PUBLIC boram_serial)
set(BORAM_SHARED_C_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wdouble-promotion)
if(BORAM_WERROR)
  list(APPEND BORAM_SHARED_C_WARNINGS -Werror)
endif()
string(REPLACE ";" " " BORAM_SHARED_C_WARNINGS "${BORAM_SHARED_C_WARNINGS}")
set_source_files_properties(
  ${PROJECT_SOURCE_DIR}/src/serial/boram_kalman.c ${PROJECT_SOURCE_DIR}/src/serial/boram_balance.c
  PROPERTIES COMPILE_FLAGS "-std=c99 ${BORAM_SHARED_C_WARNINGS}")
# boram_balance.c frames its messages with the logger's protocol code
# (src/serial/boram_protocol.c); until that is present it is left out.
if(NOT EXISTS ${PROJECT_SOURCE_DIR}/src/serial/boram_protocol.c)
  set_source_files_properties(${PROJECT_SOURCE_DIR}/src/serial/boram_balance.c
                              PROPERTIES HEADER_FILE_ONLY ON)
endif()
