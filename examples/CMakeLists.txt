# Example programs: each examples/<name>.cpp (or examples/<name>/main.cpp) is an
# executable of that name.
file(GLOB KINOJGM_EXAMPLE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
foreach(src IN LISTS KINOJGM_EXAMPLE_SOURCES)
  get_filename_component(name "${src}" NAME_WE)
  add_executable(${name} "${src}")
  target_link_libraries(${name} PRIVATE kinojgm::kinojgm kinojgm_project_options)
endforeach()

# The kinojgm-gp command-line tool (issue 5) is installed with the library.
if(TARGET kinojgm-gp)
  install(TARGETS kinojgm-gp RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
endif()

# The main demo as an end-to-end test: the whole loop (sensor, map, Kino-JSS, GP-MPC,
# true plant in wind) must reach the goal without a ground-truth collision. Its
# searches are bounded by work, not wall time, so the flight is the same on any machine.
if(KINOJGM_BUILD_TESTS)
  add_test(NAME fly_forest_reaches_the_goal_without_collision
           COMMAND fly_forest --seed 3 --out "${CMAKE_CURRENT_BINARY_DIR}/fly_forest_test.svg")
endif()
