# The torque-speed fits (src/core/torque_speed.cpp) format their messages with fmt.
target_link_libraries(boram_core PUBLIC fmt::fmt)
