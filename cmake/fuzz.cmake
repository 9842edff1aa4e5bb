# libFuzzer targets (fuzz/*.cpp, docs/reliability.md "Fuzzing"): one
# executable per file, fuzz_<name>, built only with -DBORAM_FUZZ=ON and clang
# (scripts/fuzz.sh configures build-fuzz/ so). They link just the readers they
# exercise, compiled again with coverage and the address and undefined
# sanitizers: no Ceres, no Eigen. They link Debian's libtomlplusplus as the
# real binary does (not instrumented: compiled into the targets header-only,
# toml++ 3.3.0 stops them at once on its own known faults, see
# docs/reliability.md). `--target boram_fuzz` builds all.
option(BORAM_FUZZ "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)
if(NOT BORAM_FUZZ)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang" OR NOT CMAKE_C_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "BORAM_FUZZ needs clang: -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++")
endif()

set(BORAM_FUZZ_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=undefined
                        -fno-omit-frame-pointer)
set(BORAM_FUZZ_SRC ${PROJECT_SOURCE_DIR}/src)
add_library(
  boram_fuzz_readers STATIC
  ${BORAM_FUZZ_SRC}/formats/log.cpp ${BORAM_FUZZ_SRC}/formats/atomic_file.cpp ${BORAM_FUZZ_SRC}/formats/params.cpp
  ${BORAM_FUZZ_SRC}/formats/toml_fields.cpp ${BORAM_FUZZ_SRC}/formats/experiment.cpp
  ${BORAM_FUZZ_SRC}/link/capture.cpp ${BORAM_FUZZ_SRC}/core/plausible.cpp
  ${BORAM_FUZZ_SRC}/core/servo_loop.cpp ${BORAM_FUZZ_SRC}/core/robot.cpp
  ${BORAM_FUZZ_SRC}/onboard/boram_protocol.c ${BORAM_FUZZ_SRC}/onboard/boram_frame.c
  ${BORAM_FUZZ_SRC}/onboard/boram_kalman.c)
target_include_directories(boram_fuzz_readers PUBLIC ${BORAM_FUZZ_SRC})
target_compile_options(boram_fuzz_readers PUBLIC ${BORAM_FUZZ_SANITIZE}
                       PRIVATE -fsanitize=fuzzer-no-link $<$<COMPILE_LANGUAGE:CXX>:${BORAM_WARNINGS}>)
target_link_options(boram_fuzz_readers PUBLIC -fsanitize=address,undefined)
target_link_libraries(boram_fuzz_readers PUBLIC fmt::fmt tomlplusplus::tomlplusplus)

file(GLOB BORAM_FUZZ_TARGETS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/fuzz/*.cpp)
add_custom_target(boram_fuzz)
foreach(source ${BORAM_FUZZ_TARGETS})
  get_filename_component(name ${source} NAME_WE)
  add_executable(fuzz_${name} ${source})
  set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer ${BORAM_WARNINGS})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${name} PRIVATE boram_fuzz_readers)
  add_dependencies(boram_fuzz fuzz_${name})
endforeach()
