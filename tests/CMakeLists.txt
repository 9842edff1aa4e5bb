include(GoogleTest)

# Unit tests: one executable, one file per module under test.
file(GLOB BORAM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(boram_tests ${BORAM_TEST_SOURCES})
# expat parses the figures' SVG and the report's XHTML (tests/svg_check.hpp).
find_package(EXPAT REQUIRED)
target_link_libraries(boram_tests PRIVATE boram_io GTest::gtest GTest::gtest_main EXPAT::EXPAT)
target_compile_options(boram_tests PRIVATE ${BORAM_WARNINGS})
target_precompile_headers(boram_tests PRIVATE <gtest/gtest.h> <nlohmann/json.hpp> <Eigen/Dense>)
if(BORAM_SANITIZE)
  # GCC 12 at -O1 with the sanitizers reports std::regex internals as maybe
  # uninitialised (a false positive); the release build keeps the warning.
  target_compile_options(boram_tests PRIVATE -Wno-maybe-uninitialized)
endif()
target_compile_definitions(
  boram_tests PRIVATE BORAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                      BORAM_EXE="$<TARGET_FILE:boram>")
add_dependencies(boram_tests boram)
gtest_discover_tests(boram_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
