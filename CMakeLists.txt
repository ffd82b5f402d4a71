# vtvl: one CMake project for the C++17 core, its tests, benchmarks and the
# Python extension (built by scikit-build-core through pyproject.toml).
cmake_minimum_required(VERSION 3.20)
project(vtvl VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(VTVL_BUILD_TESTS "Build the GoogleTest suite" ON)
option(VTVL_BUILD_BENCH "Build the Google Benchmark suite" ON)
option(VTVL_BUILD_PYTHON "Build the nanobind extension vtvl._core" OFF)
option(VTVL_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(VTVL_WERROR "Warnings are errors for the project's own code" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)

# SuiteSparse (Debian ships no CMake config for 5.x): AMD ordering and LDL^T.
find_path(SUITESPARSE_INCLUDE_DIR ldl.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(LDL_LIBRARY ldl REQUIRED)
find_library(AMD_LIBRARY amd REQUIRED)
find_library(SUITESPARSECONFIG_LIBRARY suitesparseconfig REQUIRED)

# The source commit the core was built from: part of every evaluation key.
execute_process(COMMAND git rev-parse --short=12 HEAD
  WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
  OUTPUT_VARIABLE VTVL_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE
  ERROR_QUIET RESULT_VARIABLE _git_rc)
if(NOT _git_rc EQUAL 0 OR VTVL_GIT_COMMIT STREQUAL "")
  set(VTVL_GIT_COMMIT "unknown")
endif()

set(VTVL_WARNINGS -Wall -Wextra)
if(VTVL_WERROR)
  list(APPEND VTVL_WARNINGS -Werror)
endif()

if(VTVL_SANITIZE)
  # GCC's -Wmaybe-uninitialized gives false positives on Eigen fixed-size
  # moves once ASan instruments the code; the Release build keeps the warning.
  list(APPEND VTVL_WARNINGS -Wno-maybe-uninitialized)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

file(GLOB_RECURSE VTVL_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/src/*.cpp)
add_library(vtvl STATIC ${VTVL_CORE_SOURCES})
target_include_directories(vtvl
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/core/src)
target_include_directories(vtvl SYSTEM PUBLIC ${SUITESPARSE_INCLUDE_DIR})
target_link_libraries(vtvl PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  ${LDL_LIBRARY} ${AMD_LIBRARY} ${SUITESPARSECONFIG_LIBRARY})
target_compile_options(vtvl PRIVATE ${VTVL_WARNINGS})
target_compile_definitions(vtvl PRIVATE VTVL_VERSION="${PROJECT_VERSION}" VTVL_GIT_COMMIT="${VTVL_GIT_COMMIT}")

if(VTVL_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB VTVL_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/core/*.cpp)
  add_executable(vtvl_tests ${VTVL_TEST_SOURCES})
  target_include_directories(vtvl_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/core/src)
  target_link_libraries(vtvl_tests PRIVATE vtvl GTest::gtest GTest::gtest_main)
  target_compile_options(vtvl_tests PRIVATE ${VTVL_WARNINGS})
  target_compile_definitions(vtvl_tests PRIVATE
    VTVL_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
    VTVL_SHARED_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../shared/data")
  include(GoogleTest)
  gtest_discover_tests(vtvl_tests WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
endif()

if(VTVL_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB VTVL_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/core/*.cpp)
  add_executable(vtvl_bench ${VTVL_BENCH_SOURCES})
  target_include_directories(vtvl_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/core/src)
  target_link_libraries(vtvl_bench PRIVATE vtvl benchmark::benchmark)
  target_compile_definitions(vtvl_bench PRIVATE VTVL_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
endif()

if(VTVL_BUILD_PYTHON)
  find_package(Python 3.9 COMPONENTS Interpreter Development.Module REQUIRED)
  execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
    OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
  find_package(nanobind CONFIG REQUIRED)
  add_subdirectory(core/python)
endif()
