# kinojgm-view: FLIGHT.json -> a self-contained flight HTML page (issue 18). Built and
# installed with the library when the viewer is enabled and CLI11 (Debian
# libcli11-dev) is found.
find_package(CLI11 2.1 QUIET)
if(NOT CLI11_FOUND)
  message(WARNING "kinojgm: kinojgm-view is not built: CLI11 was not found (apt-get install libcli11-dev)")
  return()
endif()
add_executable(kinojgm-view kinojgm_view.cpp)
target_link_libraries(kinojgm-view PRIVATE kinojgm::kinojgm CLI11::CLI11 kinojgm_project_options)
install(TARGETS kinojgm-view RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
