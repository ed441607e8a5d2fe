# The Python module `kinojgm` (pybind11): the extension kinojgm._kinojgm plus the
# package python/kinojgm/. Built into <build>/python/kinojgm so that
# PYTHONPATH=<build>/python imports it from the build tree (the tests do).
# NO_EXTRAS: no link-time optimisation (the work is in libkinojgm, which is not LTO-built;
# LTO of the bindings took minutes on two cores).
file(GLOB KINOJGM_PYTHON_BINDINGS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp")
# KinoJss<VoxelMap> and KinoRs<VoxelMap>, instantiated once (instances/searchers.hpp) for
# the module and for kinojgm_py_reference, so that both run the same object code for
# the search. Position-independent like the library; hidden, like the module's own code
# (it is linked into the module as an object file, not through --exclude-libs). Every
# function on a 64-byte boundary, so that the search's code falls on the cache lines in
# the same way in both binaries wherever the linker puts the object.
add_library(kinojgm_py_searchers OBJECT "${CMAKE_CURRENT_SOURCE_DIR}/instances/searchers.cpp")
target_link_libraries(kinojgm_py_searchers PRIVATE kinojgm::kinojgm kinojgm_project_options)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(kinojgm_py_searchers PRIVATE -falign-functions=64)
endif()
set_target_properties(kinojgm_py_searchers PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden
                                                      VISIBILITY_INLINES_HIDDEN ON)
pybind11_add_module(_kinojgm MODULE NO_EXTRAS ${KINOJGM_PYTHON_BINDINGS} $<TARGET_OBJECTS:kinojgm_py_searchers>)
target_include_directories(_kinojgm PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/instances")
target_link_libraries(_kinojgm PRIVATE kinojgm::kinojgm kinojgm_project_options)
# The static libkinojgm's symbols stay inside the module: hidden, so that the linker
# binds its calls directly instead of through the PLT (semantic interposition), which
# cost the search about 5 % against the same search in an executable.
if(CMAKE_SYSTEM_NAME STREQUAL "Linux")
  target_link_options(_kinojgm PRIVATE "LINKER:--exclude-libs,ALL")
endif()
target_compile_definitions(_kinojgm PRIVATE KINOJGM_VERSION="${PROJECT_VERSION}")
set(KINOJGM_PYTHON_BUILD_DIR "${PROJECT_BINARY_DIR}/python")
set_target_properties(_kinojgm PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${KINOJGM_PYTHON_BUILD_DIR}/kinojgm")
file(GLOB KINOJGM_PYTHON_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/kinojgm/*.py")
foreach(py IN LISTS KINOJGM_PYTHON_SOURCES)
  get_filename_component(name "${py}" NAME)
  configure_file("${py}" "${KINOJGM_PYTHON_BUILD_DIR}/kinojgm/${name}" COPYONLY)
endforeach()

# Installed under KINOJGM_PYTHON_INSTALL_DIR, relative to the install prefix; the
# default is Python3_SITEARCH relative to Python's own prefix (on Debian
# lib/python3/dist-packages), so `cmake --install build --prefix /usr` puts it where
# python3 looks. Another prefix needs PYTHONPATH=<prefix>/<that dir>.
if(NOT DEFINED KINOJGM_PYTHON_INSTALL_DIR)
  execute_process(COMMAND "${Python3_EXECUTABLE}" -c "import sys; print(sys.prefix)"
                  OUTPUT_VARIABLE KINOJGM_PYTHON_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE)
  file(RELATIVE_PATH KINOJGM_PYTHON_SITE_REL "${KINOJGM_PYTHON_PREFIX}" "${Python3_SITEARCH}")
  set(KINOJGM_PYTHON_INSTALL_DIR "${KINOJGM_PYTHON_SITE_REL}" CACHE STRING
      "Where the kinojgm Python package is installed, relative to CMAKE_INSTALL_PREFIX")
endif()
install(TARGETS _kinojgm LIBRARY DESTINATION "${KINOJGM_PYTHON_INSTALL_DIR}/kinojgm")
install(FILES ${KINOJGM_PYTHON_SOURCES} DESTINATION "${KINOJGM_PYTHON_INSTALL_DIR}/kinojgm")

if(KINOJGM_BUILD_TESTS)
  # The C++ side of the Python tests and of the binding-overhead measurement: the
  # same computations as python/tests/ on the same inputs, printed as JSON.
  add_executable(kinojgm_py_reference "${CMAKE_CURRENT_SOURCE_DIR}/tests/reference.cpp"
                                      $<TARGET_OBJECTS:kinojgm_py_searchers>)
  target_include_directories(kinojgm_py_reference PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/instances")
  target_link_libraries(kinojgm_py_reference PRIVATE kinojgm::kinojgm nlohmann_json::nlohmann_json
                                                     kinojgm_project_options)
  find_program(KINOJGM_PYTEST NAMES pytest-3 pytest)
  execute_process(COMMAND "${Python3_EXECUTABLE}" -c "import pytest" RESULT_VARIABLE KINOJGM_NO_PYTEST
                  OUTPUT_QUIET ERROR_QUIET)
  if(KINOJGM_NO_PYTEST)
    message(STATUS "kinojgm: pytest not found (apt-get install python3-pytest); the Python tests are not registered")
  else()
    add_test(NAME python_bindings
             COMMAND "${Python3_EXECUTABLE}" -m pytest -q "${CMAKE_CURRENT_SOURCE_DIR}/tests"
                     -p no:cacheprovider)
    set_tests_properties(python_bindings PROPERTIES
      TIMEOUT 900
      ENVIRONMENT "PYTHONPATH=${KINOJGM_PYTHON_BUILD_DIR};KINOJGM_PY_REFERENCE=$<TARGET_FILE:kinojgm_py_reference>;MPLBACKEND=Agg;PYTHONDONTWRITEBYTECODE=1")
  endif()
endif()
