# libFuzzer targets (KINOJGM_FUZZ=ON, clang only; scripts/fuzz builds and runs them).
# Each fuzz/<name>_fuzzer.cpp is one executable <name>_fuzzer whose seed corpus is
# fuzz/corpus/<name>/. The targets link a copy of the library's GP and model
# sources instrumented for coverage (-fsanitize=fuzzer-no-link) under ASan and UBSan,
# so the rest of kinojgm is not rebuilt.
#
# Targets: gp_model_file (the model-file loaders, src/gp/json.cpp, model_file.cpp)
# and csv (src/gp/csv_table.cpp). The YAML configuration target comes with the
# Pipeline: add fuzz/config_fuzzer.cpp and a seed corpus under fuzz/corpus/config/,
# and list the sources it needs in KINOJGM_FUZZ_SOURCES below.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "KINOJGM_FUZZ needs clang (libFuzzer); configure with -DCMAKE_CXX_COMPILER=clang++")
endif()

set(KINOJGM_FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined,float-cast-overflow -fno-sanitize-recover=all
                       -fno-omit-frame-pointer -gline-tables-only)
file(GLOB KINOJGM_FUZZ_SOURCES CONFIGURE_DEPENDS
     "${PROJECT_SOURCE_DIR}/src/gp/*.cpp" "${PROJECT_SOURCE_DIR}/src/model/*.cpp" "${PROJECT_SOURCE_DIR}/src/core/*.cpp")
add_library(kinojgm_fuzz_lib STATIC ${KINOJGM_FUZZ_SOURCES})
target_include_directories(kinojgm_fuzz_lib PUBLIC "${PROJECT_SOURCE_DIR}/include" PRIVATE "${PROJECT_SOURCE_DIR}/src")
target_compile_features(kinojgm_fuzz_lib PUBLIC cxx_std_17)
target_compile_options(kinojgm_fuzz_lib PRIVATE ${KINOJGM_FUZZ_FLAGS})
target_link_libraries(kinojgm_fuzz_lib PUBLIC Eigen3::Eigen PRIVATE ${KINOJGM_NLOPT_TARGET} nlohmann_json::nlohmann_json)

file(GLOB KINOJGM_FUZZERS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_fuzzer.cpp")
foreach(src IN LISTS KINOJGM_FUZZERS)
  get_filename_component(name "${src}" NAME_WE)
  add_executable(${name} "${src}")
  target_compile_options(${name} PRIVATE ${KINOJGM_FUZZ_FLAGS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined,float-cast-overflow)
  target_link_libraries(${name} PRIVATE kinojgm_fuzz_lib ${KINOJGM_NLOPT_TARGET})
endforeach()
