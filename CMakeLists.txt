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

# The source commit the core was built from: part of every evaluation key. Only
# core/python/module.cpp sees it (a commit recompiles that file, not the core).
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
# The core compiled once, with hidden visibility: the static library (tests,
# benchmarks, the Python extension) and the shared one (the C API) share the objects.
add_library(vtvl_objects OBJECT ${VTVL_CORE_SOURCES})
set_target_properties(vtvl_objects PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(vtvl_objects
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/core/src)
target_include_directories(vtvl_objects SYSTEM PUBLIC ${SUITESPARSE_INCLUDE_DIR})
target_link_libraries(vtvl_objects PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
target_compile_options(vtvl_objects PRIVATE ${VTVL_WARNINGS})

add_library(vtvl STATIC $<TARGET_OBJECTS:vtvl_objects>)
target_include_directories(vtvl PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core/include)
target_include_directories(vtvl SYSTEM PUBLIC ${SUITESPARSE_INCLUDE_DIR})
target_link_libraries(vtvl PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  ${LDL_LIBRARY} ${AMD_LIBRARY} ${SUITESPARSECONFIG_LIBRARY})

# The flight software as a C library for onboard use (core/include/vtvl/vtvl.h):
# libvtvl.so exporting only vtvl_* - hidden visibility, and the linker version
# script for what visibility misses (standard-library template instances) -
# with install rules, a pkg-config file and a CMake package config. Not in the
# Python wheel (scikit-build-core installs only the extension and its data).
if(NOT SKBUILD)
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  set(VTVL_CAPI_DIR ${CMAKE_CURRENT_SOURCE_DIR}/core/capi)
  add_library(vtvl_shared SHARED $<TARGET_OBJECTS:vtvl_objects>)
  set_target_properties(vtvl_shared PROPERTIES OUTPUT_NAME vtvl EXPORT_NAME vtvl
    VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
    LINK_DEPENDS ${VTVL_CAPI_DIR}/vtvl.map)
  target_include_directories(vtvl_shared INTERFACE
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/core/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(vtvl_shared PRIVATE ${LDL_LIBRARY} ${AMD_LIBRARY} ${SUITESPARSECONFIG_LIBRARY})
  target_link_options(vtvl_shared PRIVATE -Wl,--version-script=${VTVL_CAPI_DIR}/vtvl.map -Wl,--no-undefined)

  install(TARGETS vtvl_shared EXPORT vtvlTargets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(FILES ${CMAKE_CURRENT_SOURCE_DIR}/core/include/vtvl/vtvl.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/vtvl)
  file(RELATIVE_PATH VTVL_PC_TO_PREFIX /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
  configure_file(${VTVL_CAPI_DIR}/vtvl.pc.in ${CMAKE_CURRENT_BINARY_DIR}/vtvl.pc @ONLY)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/vtvl.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
  install(EXPORT vtvlTargets NAMESPACE vtvl:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vtvl)
  configure_package_config_file(${VTVL_CAPI_DIR}/vtvlConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/vtvlConfig.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vtvl)
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/vtvlConfigVersion.cmake
    COMPATIBILITY SameMinorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/vtvlConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/vtvlConfigVersion.cmake
    DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vtvl)
endif()

# Software in the loop (core/sil/, README "Software in the loop"): the vehicle's LCM messages
# (schemas/lcm/sil/*.lcm) generated in C by lcm-gen, the flight-software process vtvl_fsw_lcm (a C
# program on the C API: libvtvl.so, or the static core inside the Python wheel) and the plant's
# link (core/sil/plant_link.cpp, in the Python extension: `vtvl plant`).
find_program(LCM_GEN lcm-gen REQUIRED)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
file(GLOB VTVL_SIL_TYPES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/schemas/lcm/sil/*.lcm)
set(VTVL_SIL_C_OUT ${CMAKE_CURRENT_BINARY_DIR}/lcmtypes_c)
set(VTVL_SIL_C_SOURCES)
foreach(_t IN LISTS VTVL_SIL_TYPES)
  get_filename_component(_n ${_t} NAME_WE)
  list(APPEND VTVL_SIL_C_SOURCES ${VTVL_SIL_C_OUT}/vtvl_sil_${_n}.c)
endforeach()
add_custom_command(OUTPUT ${VTVL_SIL_C_SOURCES}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${VTVL_SIL_C_OUT}
  COMMAND ${LCM_GEN} -c --c-cpath ${VTVL_SIL_C_OUT} --c-hpath ${VTVL_SIL_C_OUT} ${VTVL_SIL_TYPES}
  DEPENDS ${VTVL_SIL_TYPES}
  COMMENT "lcm-gen: C bindings of schemas/lcm/sil/*.lcm")
add_library(vtvl_sil_types STATIC ${VTVL_SIL_C_SOURCES})
target_include_directories(vtvl_sil_types PUBLIC ${VTVL_SIL_C_OUT})
target_link_libraries(vtvl_sil_types PUBLIC PkgConfig::LCM)

add_library(vtvl_sil_plant STATIC ${CMAKE_CURRENT_SOURCE_DIR}/core/sil/plant_link.cpp)
target_include_directories(vtvl_sil_plant PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core)
target_link_libraries(vtvl_sil_plant PUBLIC vtvl vtvl_sil_types)
target_compile_options(vtvl_sil_plant PRIVATE ${VTVL_WARNINGS})

add_executable(vtvl_fsw_lcm ${CMAKE_CURRENT_SOURCE_DIR}/core/sil/fsw_lcm.c)
set_target_properties(vtvl_fsw_lcm PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_compile_options(vtvl_fsw_lcm PRIVATE ${VTVL_WARNINGS})
if(SKBUILD)
  # The wheel has no libvtvl.so: the static core (C++), its C API inside; installed as vtvl/bin/.
  target_link_libraries(vtvl_fsw_lcm PRIVATE vtvl vtvl_sil_types m)
  set_target_properties(vtvl_fsw_lcm PROPERTIES LINKER_LANGUAGE CXX)
  install(TARGETS vtvl_fsw_lcm RUNTIME DESTINATION vtvl/bin)
else()
  target_link_libraries(vtvl_fsw_lcm PRIVATE vtvl_shared vtvl_sil_types m)
endif()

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

  # The C API as a flight team links it (tests/capi/): the library installed to a
  # temporary prefix, a C99 program compiled through pkg-config flying the prediction
  # model, checked bit for bit against the same loop in C++ (vtvl_capi_reference),
  # the docs' example compiled; and the exported symbols. Registered for the
  # non-sanitised build only: an ASan-instrumented libvtvl.so needs the sanitiser
  # runtime preloaded into the plain C program, so there it would test the set-up,
  # not the library (the ASan build runs the same code through vtvl_tests).
  if(NOT VTVL_SANITIZE AND NOT SKBUILD)
    add_executable(vtvl_capi_reference ${CMAKE_CURRENT_SOURCE_DIR}/tests/capi/capi_reference.cpp)
    target_link_libraries(vtvl_capi_reference PRIVATE vtvl)
    target_include_directories(vtvl_capi_reference PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/core/src)
    # The sensor samples are computed in C and in C++: neither may fuse a multiply-add.
    target_compile_options(vtvl_capi_reference PRIVATE ${VTVL_WARNINGS} -ffp-contract=off)
    add_test(NAME capi_c99_program_vs_cpp
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tests/capi/run_c_test.sh ${CMAKE_CURRENT_BINARY_DIR}
              ${CMAKE_CURRENT_SOURCE_DIR} $<TARGET_FILE:vtvl_capi_reference> ${CMAKE_C_COMPILER})
    add_test(NAME capi_exported_symbols
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tests/capi/check_symbols.sh $<TARGET_FILE:vtvl_shared>)
  endif()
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

  # The LCM message types of the service (schemas/lcm/*.lcm), generated by
  # lcm-gen at build time and installed as the package vtvl.lcmtypes.
  file(GLOB VTVL_LCM_TYPES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/schemas/lcm/*.lcm)
  set(VTVL_LCM_OUT ${CMAKE_CURRENT_BINARY_DIR}/lcmtypes)
  add_custom_command(OUTPUT ${VTVL_LCM_OUT}/vtvl_lcm/__init__.py
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${VTVL_LCM_OUT}/vtvl_lcm
    COMMAND ${LCM_GEN} -p --ppath ${VTVL_LCM_OUT} ${VTVL_LCM_TYPES}
    DEPENDS ${VTVL_LCM_TYPES}
    COMMENT "lcm-gen: Python bindings of schemas/lcm/*.lcm")
  # The vehicle's messages of software in the loop (schemas/lcm/sil/), as vtvl.lcmtypes.sil.
  add_custom_command(OUTPUT ${VTVL_LCM_OUT}/vtvl_sil/__init__.py
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${VTVL_LCM_OUT}/vtvl_sil
    COMMAND ${LCM_GEN} -p --ppath ${VTVL_LCM_OUT} ${VTVL_SIL_TYPES}
    DEPENDS ${VTVL_SIL_TYPES}
    COMMENT "lcm-gen: Python bindings of schemas/lcm/sil/*.lcm")
  add_custom_target(vtvl_lcmtypes ALL DEPENDS ${VTVL_LCM_OUT}/vtvl_lcm/__init__.py ${VTVL_LCM_OUT}/vtvl_sil/__init__.py)
  install(DIRECTORY ${VTVL_LCM_OUT}/vtvl_lcm/ DESTINATION vtvl/lcmtypes FILES_MATCHING PATTERN "*.py")
  install(DIRECTORY ${VTVL_LCM_OUT}/vtvl_sil/ DESTINATION vtvl/lcmtypes/sil FILES_MATCHING PATTERN "*.py")

  # The package data (vtvl/resources.py: its LAYOUT names the folders): the checkout's schemas and
  # shipped jobs, installed under vtvl/_data/ with the same relative paths. A wheel only: an editable
  # install reads the checkout itself, so edits there take effect without a reinstall.
  if(NOT SKBUILD_STATE STREQUAL "editable")
    execute_process(COMMAND "${Python_EXECUTABLE}" -c
        "import runpy, sys; print(';'.join(runpy.run_path(sys.argv[1])['LAYOUT'].values()))"
        ${CMAKE_CURRENT_SOURCE_DIR}/vtvl/resources.py
      OUTPUT_VARIABLE VTVL_DATA_DIRS OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vtvl/resources.py)
    foreach(_dir IN LISTS VTVL_DATA_DIRS)
      install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${_dir}/ DESTINATION vtvl/_data/${_dir})
    endforeach()
  endif()
endif()
