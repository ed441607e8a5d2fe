# Google Benchmark programs (benchmarks/*_bench.cpp) and the paper-table
# reproductions (benchmarks/table*.cpp, plain executables with their own CLI).
find_package(benchmark QUIET)
if(NOT benchmark_FOUND)
  message(FATAL_ERROR "kinojgm: Google Benchmark was not found; apt-get install libbenchmark-dev "
                      "(or configure with -DKINOJGM_BUILD_BENCHMARKS=OFF)")
endif()

# Ipopt (Debian coinor-libipopt-dev) is an optional reference for mpc_bench only (the
# same NLP solved in the same binary); without it BM_Ipopt reports a skip.
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(KINOJGM_BENCH_IPOPT QUIET IMPORTED_TARGET ipopt)
endif()

file(GLOB KINOJGM_BENCH_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp")
foreach(src IN LISTS KINOJGM_BENCH_SOURCES)
  get_filename_component(name "${src}" NAME_WE)
  add_executable(${name} "${src}")
  target_link_libraries(${name} PRIVATE kinojgm::kinojgm benchmark::benchmark kinojgm_project_options)
  if(name STREQUAL "mpc_bench")
    # The NLP reference lives with the tests (tests/mpc_nlp_reference.hpp).
    target_include_directories(${name} PRIVATE "${PROJECT_SOURCE_DIR}/tests")
    if(KINOJGM_BENCH_IPOPT_FOUND)
      target_link_libraries(${name} PRIVATE PkgConfig::KINOJGM_BENCH_IPOPT)
      target_compile_definitions(${name} PRIVATE KINOJGM_HAVE_IPOPT=1)
    endif()
  endif()
endforeach()

file(GLOB KINOJGM_TABLE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/table*.cpp")
foreach(src IN LISTS KINOJGM_TABLE_SOURCES)
  get_filename_component(name "${src}" NAME_WE)
  add_executable(${name} "${src}")
  # kinojgm_cli: the shared command line (examples/kinojgm_cli.hpp); nlohmann for --json.
  target_link_libraries(${name} PRIVATE kinojgm::kinojgm kinojgm_cli nlohmann_json::nlohmann_json
                                        kinojgm_project_options)
endforeach()

# voxel_map_bench measures VoxelMap against OctoMap's OcTree when Debian's
# liboctomap-dev is installed (a benchmark-only peer: the library never links it);
# without it the OctoMap cases are skipped with a message.
find_package(octomap QUIET)
if(TARGET voxel_map_bench AND octomap_FOUND)
  target_include_directories(voxel_map_bench SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
  target_link_libraries(voxel_map_bench PRIVATE ${OCTOMAP_LIBRARIES})
  target_compile_definitions(voxel_map_bench PRIVATE KINOJGM_HAVE_OCTOMAP=1)
endif()

# The Table II benchmark end to end on a small set (benchmarks/table2_smoke.sh): schema of
# its outputs and shards merging to the unsharded result. Labelled `flight` with the soak.
if(KINOJGM_BUILD_TESTS AND TARGET table2_closed_loop)
  add_test(NAME table2_closed_loop_smoke
           COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/table2_smoke.sh" $<TARGET_FILE:table2_closed_loop>
                   "${CMAKE_CURRENT_BINARY_DIR}/table2_smoke")
  set_tests_properties(table2_closed_loop_smoke PROPERTIES LABELS flight TIMEOUT 1200)
endif()

# hpipm_compare: RiccatiIpm against HPIPM on the same QPs (issue 19). HPIPM and BLASFEO
# are not Debian packages: build them outside the project and configure with
# -DKINOJGM_HPIPM_DIR=<their install prefix> (docs/BENCHMARKS.md, "RiccatiIpm against HPIPM").
set(KINOJGM_HPIPM_DIR "" CACHE PATH "Install prefix of HPIPM and BLASFEO, for benchmarks/hpipm_compare (optional)")
if(KINOJGM_HPIPM_DIR)
  find_library(KINOJGM_HPIPM_LIB hpipm PATHS "${KINOJGM_HPIPM_DIR}/lib" NO_DEFAULT_PATH REQUIRED)
  find_library(KINOJGM_BLASFEO_LIB blasfeo PATHS "${KINOJGM_HPIPM_DIR}/lib" NO_DEFAULT_PATH REQUIRED)
  add_executable(hpipm_compare "${CMAKE_CURRENT_SOURCE_DIR}/hpipm_compare.cpp")
  target_include_directories(hpipm_compare PRIVATE "${PROJECT_SOURCE_DIR}/tests" "${CMAKE_CURRENT_SOURCE_DIR}")
  target_include_directories(hpipm_compare SYSTEM PRIVATE "${KINOJGM_HPIPM_DIR}/include")
  target_link_libraries(hpipm_compare PRIVATE kinojgm::kinojgm benchmark::benchmark kinojgm_project_options
                                              "${KINOJGM_HPIPM_LIB}" "${KINOJGM_BLASFEO_LIB}" m)
endif()
