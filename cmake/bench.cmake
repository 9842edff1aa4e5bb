# Benchmarks: one `boram_bench` executable from bench/*.cpp. Each file
# registers its own section (bench/bench.hpp); `boram_bench` runs them all,
# `boram_bench SECTION...` only those named. Not run by CTest: timings and
# Monte-Carlo tables go to docs/benchmarks.md, not into tests.
file(GLOB BORAM_BENCH_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/bench/*.cpp)
# Not in the sanitizer build: nothing runs them there.
if(NOT BORAM_SANITIZE)
  add_executable(boram_bench ${BORAM_BENCH_SOURCES})
  target_include_directories(boram_bench PRIVATE ${PROJECT_SOURCE_DIR}/bench)
  target_link_libraries(boram_bench PRIVATE boram_workflow boram_test_fixtures)
  target_compile_definitions(boram_bench PRIVATE BORAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_compile_options(boram_bench PRIVATE ${BORAM_WARNINGS})
endif()
