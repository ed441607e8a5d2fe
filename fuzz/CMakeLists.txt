# libFuzzer targets (KINOJGM_FUZZ=ON, clang only; scripts/fuzz builds and runs them).
# Each fuzz/<name>_fuzzer.cpp is one executable <name>_fuzzer whose seed corpus is
# fuzz/corpus/<name>/. The targets link a copy of the library's GP and model
# sources instrumented for coverage (-fsanitize=fuzzer-no-link) under ASan and UBSan,
# so the rest of kinojgm is not rebuilt.
#
# Targets: gp_model_file (the model-file loaders, src/gp/json.cpp, model_file.cpp),
# csv (src/gp/csv_table.cpp), flight_json (the FLIGHT.json reader and writer,
# src/io/flight_json.cpp over nlohmann-json) and config (the PipelineOptions YAML reader,
# src/pipeline/pipeline_yaml.cpp, with the validate() of every options struct; the
# yaml-cpp parser under it is Debian's, not instrumented).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "KINOJGM_FUZZ needs clang (libFuzzer); configure with -DCMAKE_CXX_COMPILER=clang++")
endif()

set(KINOJGM_FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined,float-cast-overflow -fno-sanitize-recover=all
                       -fno-omit-frame-pointer -gline-tables-only)
file(GLOB KINOJGM_FUZZ_SOURCES CONFIGURE_DEPENDS
     "${PROJECT_SOURCE_DIR}/src/gp/*.cpp" "${PROJECT_SOURCE_DIR}/src/model/*.cpp" "${PROJECT_SOURCE_DIR}/src/core/*.cpp"
     "${PROJECT_SOURCE_DIR}/src/pipeline/*.cpp")
# The option structs' validate() bodies the config target reaches.
list(APPEND KINOJGM_FUZZ_SOURCES
     "${PROJECT_SOURCE_DIR}/src/map/voxel_map_params.cpp" "${PROJECT_SOURCE_DIR}/src/map/ray_walk.cpp"
     "${PROJECT_SOURCE_DIR}/src/map/ray_walk_avx2.cpp" "${PROJECT_SOURCE_DIR}/src/map/ray_walk_avx512.cpp"
     "${PROJECT_SOURCE_DIR}/src/search/search_params.cpp"
     "${PROJECT_SOURCE_DIR}/src/search/grid_astar.cpp" "${PROJECT_SOURCE_DIR}/src/corridor/corridor_options.cpp"
     "${PROJECT_SOURCE_DIR}/src/mpc/mpc_options.cpp" "${PROJECT_SOURCE_DIR}/src/mpc/riccati_ipm.cpp"
     "${PROJECT_SOURCE_DIR}/src/mpc/riccati_stage_avx2.cpp"
     "${PROJECT_SOURCE_DIR}/src/estimation/external_force_estimator_options.cpp"
     "${PROJECT_SOURCE_DIR}/src/world/depth_sensor.cpp" "${PROJECT_SOURCE_DIR}/src/world/obstacle_world.cpp")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  # As in the library (source properties do not cross directories).
  set_source_files_properties("${PROJECT_SOURCE_DIR}/src/map/ray_walk_avx2.cpp" PROPERTIES COMPILE_OPTIONS "-mavx2")
  set_source_files_properties("${PROJECT_SOURCE_DIR}/src/map/ray_walk_avx512.cpp" PROPERTIES COMPILE_OPTIONS "-mavx512f")
  set_source_files_properties("${PROJECT_SOURCE_DIR}/src/mpc/riccati_stage_avx2.cpp"
                              PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
endif()
list(APPEND KINOJGM_FUZZ_SOURCES "${PROJECT_SOURCE_DIR}/src/io/flight_json.cpp"
     "${PROJECT_SOURCE_DIR}/src/io/flight_record.cpp" "${PROJECT_SOURCE_DIR}/src/io/atomic_file.cpp")
add_library(kinojgm_fuzz_lib STATIC ${KINOJGM_FUZZ_SOURCES})
target_include_directories(kinojgm_fuzz_lib PUBLIC "${PROJECT_SOURCE_DIR}/include" PRIVATE "${PROJECT_SOURCE_DIR}/src")
target_compile_features(kinojgm_fuzz_lib PUBLIC cxx_std_17)
target_compile_options(kinojgm_fuzz_lib PRIVATE ${KINOJGM_FUZZ_FLAGS})
target_link_libraries(kinojgm_fuzz_lib PUBLIC Eigen3::Eigen PRIVATE fcl ${KINOJGM_NLOPT_TARGET} ${KINOJGM_YAML_CPP_TARGET}
                      nlohmann_json::nlohmann_json)

file(GLOB KINOJGM_FUZZERS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_fuzzer.cpp")
foreach(src IN LISTS KINOJGM_FUZZERS)
  get_filename_component(name "${src}" NAME_WE)
  add_executable(${name} "${src}")
  target_compile_options(${name} PRIVATE ${KINOJGM_FUZZ_FLAGS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined,float-cast-overflow)
  target_link_libraries(${name} PRIVATE kinojgm_fuzz_lib fcl ${KINOJGM_NLOPT_TARGET} ${KINOJGM_YAML_CPP_TARGET})
endforeach()
