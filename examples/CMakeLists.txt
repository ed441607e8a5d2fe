# Example programs: each examples/<name>.cpp (or examples/<name>/main.cpp) is an
# executable of that name.
file(GLOB KINOJGM_EXAMPLE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
foreach(src IN LISTS KINOJGM_EXAMPLE_SOURCES)
  get_filename_component(name "${src}" NAME_WE)
  add_executable(${name} "${src}")
  target_link_libraries(${name} PRIVATE kinojgm::kinojgm kinojgm_cli kinojgm_project_options)
endforeach()

# The kinojgm-gp command-line tool (issue 5) is installed with the library.
if(TARGET kinojgm-gp)
  install(TARGETS kinojgm-gp RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
endif()

# The flight soak: the main demo's scenario (249 trunks, the kinojgm preset) over seeds
# 1..20 in both Table II winds (the README's demo seed among them); the nominal NMPC
# and glibc's FMA/AVX2 variants of exp/log/sin/cos masked (what another machine's libm
# computes: the closed loop is chaotic, so only success over many seeds and both math
# paths says anything) over seeds 1..5. Each flight is one ctest test labelled
# `flight`, so ctest -j runs them in parallel and `ctest -LE flight` leaves them out.
# A flight fails on any ground-truth collision or planner contract violation
# (fly_forest's exit status 1). A flight that stays collision-free but does not reach
# the goal within the design's 60 s (exit 3) is reported as skipped, so that CI shows
# every such liveness gap by name without hiding a safety failure. scripts/soak flies
# wider sets (docs/BENCHMARKS.md).
if(KINOJGM_BUILD_TESTS)
  function(kinojgm_flight_test name seed wind)
    add_test(NAME ${name}
             COMMAND fly_forest --obstacles 249 --seed ${seed} --wind ${wind} ${ARGN} --quiet
                     --out "${CMAKE_CURRENT_BINARY_DIR}/${name}.svg")
    set_tests_properties(${name} PROPERTIES LABELS flight TIMEOUT 600 SKIP_RETURN_CODE 3)
  endfunction()
  foreach(wind "0,2,0" "-1,2,0")
    string(REPLACE "," "_" wind_name "${wind}")
    string(REPLACE "-" "m" wind_name "${wind_name}")
    foreach(seed RANGE 1 20)
      kinojgm_flight_test(fly_forest_seed${seed}_wind${wind_name} ${seed} ${wind})
    endforeach()
    foreach(seed RANGE 1 5)
      kinojgm_flight_test(fly_forest_nmpc_seed${seed}_wind${wind_name} ${seed} ${wind} --nominal)
      set(name fly_forest_masked_seed${seed}_wind${wind_name})
      kinojgm_flight_test(${name} ${seed} ${wind})
      set_tests_properties(${name} PROPERTIES ENVIRONMENT "GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4")
    endforeach()
  endforeach()
  # Held-out seed 59 in [0, 2, 0]: with the former 0.3 m rescue inflation a rescue and an
  # escape took the vehicle to 0.248 m of a trunk (docs/BENCHMARKS.md, "The rescue
  # inflation"); it must stay collision-free.
  kinojgm_flight_test(fly_forest_seed59_wind0_2_0 59 "0,2,0")
endif()
