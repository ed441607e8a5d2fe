cmake_minimum_required(VERSION 3.20)

project(kinojgm
  VERSION 0.1.0
  DESCRIPTION "Quadrotor kinodynamic route search, corridors and GP-augmented MPC in wind"
  LANGUAGES CXX)

# Tests, examples, benchmarks and warnings-as-errors only when we are the top-level
# project, so that add_subdirectory()/FetchContent users get none of them.
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(KINOJGM_TOP_LEVEL ON)
else()
  set(KINOJGM_TOP_LEVEL OFF)
endif()

option(KINOJGM_BUILD_TESTS "Build the GoogleTest suite" ${KINOJGM_TOP_LEVEL})
option(KINOJGM_BUILD_EXAMPLES "Build the example programs" ${KINOJGM_TOP_LEVEL})
option(KINOJGM_BUILD_BENCHMARKS "Build the Google Benchmark programs and table reproductions" ${KINOJGM_TOP_LEVEL})
option(KINOJGM_SANITIZE "Build project targets with -fsanitize=address,undefined" OFF)
option(KINOJGM_WERROR "Treat warnings as errors in project targets" ${KINOJGM_TOP_LEVEL})
option(KINOJGM_FUZZ "Build the libFuzzer targets in fuzz/ (clang only; see scripts/fuzz)" OFF)
# KINOJGM_PYTHON (the Python module, python/) is defined below: ON when Python 3
# (interpreter and headers) and pybind11 are found.

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
include(KinojgmDependencies)
include(KinojgmWarnings)

# ---------------------------------------------------------------------------
# The library: headers in include/kinojgm, the non-template parts in src/.
# Every src/**/*.cpp belongs to the library (one concept per file, see STYLE.md),
# so adding a module never means editing a list here.
file(GLOB_RECURSE KINOJGM_SOURCES CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/src/*.cpp")
add_library(kinojgm ${KINOJGM_SOURCES})
# The AVX2 and AVX-512 ray walks of VoxelMap's scan insertion, the GP's AVX2
# rational-quadratic kernel sum and RiccatiIpm's AVX2+FMA stage kernels are the only
# code built for AVX2 or AVX-512; each runs only after a run-time CPU check, so the
# library stays baseline x86-64.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$" AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set_source_files_properties("${PROJECT_SOURCE_DIR}/src/map/ray_walk_avx2.cpp" PROPERTIES COMPILE_OPTIONS "-mavx2")
  set_source_files_properties("${PROJECT_SOURCE_DIR}/src/map/ray_walk_avx512.cpp" PROPERTIES COMPILE_OPTIONS "-mavx512f")
  # The GP kernel sum without FMA: it must round as the SSE2 path does (bit for bit).
  set_source_files_properties("${PROJECT_SOURCE_DIR}/src/gp/kernel_sum_avx2.cpp" PROPERTIES COMPILE_OPTIONS "-mavx2")
  # Likewise RiccatiIpm's AVX2+FMA stage factorisation (detail::cpuHasAvx2Fma() guards it).
  set_source_files_properties("${PROJECT_SOURCE_DIR}/src/mpc/riccati_stage_avx2.cpp"
                              PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
endif()
add_library(kinojgm::kinojgm ALIAS kinojgm)
target_compile_features(kinojgm PUBLIC cxx_std_17)
set_target_properties(kinojgm PROPERTIES
  CXX_EXTENSIONS OFF
  POSITION_INDEPENDENT_CODE ON
  VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR}
  EXPORT_NAME kinojgm)
target_include_directories(kinojgm PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(kinojgm
  PUBLIC Eigen3::Eigen Threads::Threads  # std::thread in the headers (Pipeline's worker, VoxelMap's insert_threads)
  PRIVATE fcl ${KINOJGM_NLOPT_TARGET} ${KINOJGM_YAML_CPP_TARGET} $<BUILD_INTERFACE:kinojgm_project_options>
          # Header-only, used by src/io and src/gp only: consumers of the installed library need none of it.
          $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
# The flight viewer (KINOJGM_VIEWER): three.js inlined into writeFlightHtml()'s pages.
include(KinojgmViewer)

# ---------------------------------------------------------------------------
include(KinojgmInstall)

# kinojgm-view (before tests/, whose viewer tests use it).
if(KINOJGM_VIEWER_ENABLED)
  add_subdirectory(tools)
endif()

if(KINOJGM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
# The command-line convention of every executable (examples/kinojgm_cli.hpp, on
# CLI11 from Debian's libcli11-dev, header-only): a build-time helper, not installed.
if(KINOJGM_BUILD_EXAMPLES OR KINOJGM_BUILD_BENCHMARKS OR KINOJGM_BUILD_TESTS)
  kinojgm_require(CLI11 libcli11-dev 2.1)
  add_library(kinojgm_cli INTERFACE)
  target_include_directories(kinojgm_cli INTERFACE "${PROJECT_SOURCE_DIR}/examples")
  target_link_libraries(kinojgm_cli INTERFACE CLI11::CLI11)
  target_compile_definitions(kinojgm_cli INTERFACE KINOJGM_VERSION="${PROJECT_VERSION}")
endif()

if(KINOJGM_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(KINOJGM_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(KINOJGM_FUZZ)
  add_subdirectory(fuzz)
endif()

# ---------------------------------------------------------------------------
# Python bindings (python/): on by default when Python 3 (Interpreter and
# Development) and pybind11 (Debian python3-dev, pybind11-dev) are found.
find_package(Python3 COMPONENTS Interpreter Development QUIET)
if(Python3_FOUND)
  find_package(pybind11 CONFIG QUIET)
endif()
if(Python3_FOUND AND pybind11_FOUND AND KINOJGM_SANITIZE)
  # An ASan-instrumented module cannot load into the uninstrumented interpreter.
  set(KINOJGM_PYTHON_DEFAULT OFF)
  message(STATUS "kinojgm: Python bindings OFF by default with KINOJGM_SANITIZE")
elseif(Python3_FOUND AND pybind11_FOUND)
  set(KINOJGM_PYTHON_DEFAULT ${KINOJGM_TOP_LEVEL})
else()
  set(KINOJGM_PYTHON_DEFAULT OFF)
endif()
option(KINOJGM_PYTHON "Build the kinojgm Python module (pybind11)" ${KINOJGM_PYTHON_DEFAULT})
if(KINOJGM_PYTHON)
  if(NOT (Python3_FOUND AND pybind11_FOUND))
    message(FATAL_ERROR "kinojgm: KINOJGM_PYTHON needs Python 3 with its headers and pybind11; on Debian\n"
                        "  apt-get install python3-dev pybind11-dev python3-numpy\nor run scripts/install-deps.")
  endif()
  add_subdirectory(python)
elseif(NOT (Python3_FOUND AND pybind11_FOUND))
  message(STATUS "kinojgm: Python bindings OFF (Python 3 headers or pybind11 not found; "
                 "apt-get install python3-dev pybind11-dev python3-numpy)")
endif()
