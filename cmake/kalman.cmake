# The attitude filter (src/serial/boram_kalman.c) is plain C shared with the
# balancing firmware; the host's analysis in src/core (imu_kalman.cpp) replays
# logs through it, so the core links the serial library, and the file gets the
# project's full warnings (as C: no -Wpedantic surprises from C++ rules).
target_link_libraries(boram_core PUBLIC boram_serial)
set(BORAM_KALMAN_C_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wdouble-promotion)
if(BORAM_WERROR)
  list(APPEND BORAM_KALMAN_C_WARNINGS -Werror)
endif()
string(REPLACE ";" " " BORAM_KALMAN_C_WARNINGS "${BORAM_KALMAN_C_WARNINGS}")
set_source_files_properties(${PROJECT_SOURCE_DIR}/src/serial/boram_kalman.c
                            PROPERTIES COMPILE_FLAGS "-std=c99 ${BORAM_KALMAN_C_WARNINGS}")
