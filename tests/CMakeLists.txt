# One GoogleTest executable per tests/<module>_test.cpp, each registered as one ctest
# test (so that ctest -j2 runs modules in parallel and expensive fixtures are built
# once per module).
find_package(GTest QUIET)
if(NOT GTest_FOUND)
  message(FATAL_ERROR "kinojgm: GoogleTest was not found; apt-get install libgtest-dev libgmock-dev "
                      "(or configure with -DKINOJGM_BUILD_TESTS=OFF)")
endif()

# Ipopt (Debian coinor-libipopt-dev) is an optional, test-only reference for the MPC
# tests (tests/mpc_*_test.cpp); without it those cases are skipped with a message.
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(KINOJGM_IPOPT QUIET IMPORTED_TARGET ipopt)
endif()

file(GLOB KINOJGM_TEST_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp")
foreach(src IN LISTS KINOJGM_TEST_SOURCES)
  get_filename_component(name "${src}" NAME_WE)
  add_executable(${name} "${src}")
  target_link_libraries(${name} PRIVATE kinojgm::kinojgm GTest::gtest_main GTest::gmock kinojgm_project_options)
  target_include_directories(${name} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  # Committed test data (tests/data/), e.g. model files written by earlier versions.
  target_compile_definitions(${name} PRIVATE KINOJGM_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
  if(name STREQUAL "gp_io_test" OR name STREQUAL "cli_test")
    # The shared command line (examples/kinojgm_cli.hpp); gp_io_test runs kinojgm-gp in-process.
    target_link_libraries(${name} PRIVATE kinojgm_cli)
  endif()
  if(name MATCHES "^mpc_" AND KINOJGM_IPOPT_FOUND)
    target_link_libraries(${name} PRIVATE PkgConfig::KINOJGM_IPOPT)
    target_compile_definitions(${name} PRIVATE KINOJGM_HAVE_IPOPT=1)
  endif()
  if(name STREQUAL "pipeline_yaml_test")
    # The committed preset files, and their copies in the build tree (KinojgmInstall.cmake).
    target_compile_definitions(${name} PRIVATE KINOJGM_SOURCE_CONFIGS_DIR="${PROJECT_SOURCE_DIR}/configs"
                                               KINOJGM_BUILD_CONFIGS_DIR="${PROJECT_BINARY_DIR}/configs")
  endif()
  add_test(NAME ${name} COMMAND ${name} --gtest_color=no)
  set_tests_properties(${name} PROPERTIES TIMEOUT 900)
endforeach()

# io_flight_test checks that the page's embedded data are valid JSON.
if(TARGET io_flight_test)
  target_link_libraries(io_flight_test PRIVATE nlohmann_json::nlohmann_json)
endif()

# The installed package works for a consumer: install into a staging prefix, then
# configure, build and run tests/consumer against it.
add_test(NAME consumer_find_package
  COMMAND ${CMAKE_COMMAND}
    -DKINOJGM_BINARY_DIR=${PROJECT_BINARY_DIR}
    -DKINOJGM_CONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
    -DKINOJGM_STAGE_DIR=${PROJECT_BINARY_DIR}/consumer-stage
    -DKINOJGM_CONSUMER_BINARY_DIR=${PROJECT_BINARY_DIR}/consumer-build
    -DKINOJGM_BUILD_TYPE=$<CONFIG>
    -DKINOJGM_CONSUMER_SANITIZE=${KINOJGM_SANITIZE}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
set_tests_properties(consumer_find_package PROPERTIES TIMEOUT 600)

# The flight viewer (issue 18): make_flight writes a short flight's FLIGHT.json,
# kinojgm-view turns it into a page, and viewer_browser_test.mjs opens that page in
# headless Chromium over the DevTools protocol (no console error, expected object
# counts, the slider moves the vehicle, a non-blank screenshot). Skipped (exit 77)
# when chromium is missing.
if(TARGET kinojgm-view)
  add_executable(make_flight viewer/make_flight.cpp)
  target_link_libraries(make_flight PRIVATE kinojgm::kinojgm kinojgm_project_options)
  target_compile_definitions(io_flight_test PRIVATE
    KINOJGM_VIEW_EXE="$<TARGET_FILE:kinojgm-view>")
  add_dependencies(io_flight_test kinojgm-view)
  find_program(KINOJGM_CHROMIUM_EXECUTABLE NAMES chromium chromium-browser google-chrome)
  set(_chromium "${KINOJGM_CHROMIUM_EXECUTABLE}")
  if(NOT _chromium)
    set(_chromium "")
  endif()
  add_test(NAME viewer_browser
    COMMAND "${KINOJGM_NODE_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/viewer/viewer_browser_test.mjs"
            --make-flight "$<TARGET_FILE:make_flight>" --view "$<TARGET_FILE:kinojgm-view>"
            --chromium "${_chromium}" --out-dir "${CMAKE_CURRENT_BINARY_DIR}/viewer")
  set_tests_properties(viewer_browser PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 180)
  # The 10 MB budget of a 60 s flight's page (make_flight --long: 249 trunks, a map
  # snapshot per replan), no browser needed.
  add_test(NAME viewer_page_size_60s
    COMMAND "${KINOJGM_NODE_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/viewer/viewer_browser_test.mjs"
            --size-only 1 --make-flight "$<TARGET_FILE:make_flight>" --view "$<TARGET_FILE:kinojgm-view>"
            --out-dir "${CMAKE_CURRENT_BINARY_DIR}/viewer")
  set_tests_properties(viewer_page_size_60s PROPERTIES TIMEOUT 180)
else()
  # Named in the test list all the same, so a machine without node says why.
  add_test(NAME viewer_browser
    COMMAND sh -c "echo 'SKIP: the flight viewer is not built (KINOJGM_VIEWER=OFF, or node, npm or CLI11 missing when kinojgm was configured)'; exit 77")
  set_tests_properties(viewer_browser PROPERTIES SKIP_RETURN_CODE 77)
endif()
