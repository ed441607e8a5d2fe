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
