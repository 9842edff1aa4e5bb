# boram_bench: accuracy and timing tables (bench/*.cpp, one file per section).
file(GLOB BORAM_BENCH_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/bench/*.cpp)
if(BORAM_BENCH_SOURCES)
  add_executable(boram_bench ${BORAM_BENCH_SOURCES})
  target_link_libraries(boram_bench PRIVATE boram_io)
  target_include_directories(boram_bench PRIVATE ${PROJECT_SOURCE_DIR}/bench)
  target_compile_options(boram_bench PRIVATE ${BORAM_WARNINGS})
endif()
