# Finds the library's dependencies. Every one comes from a Debian package; when one
# is missing, configure stops with the name of the package that provides it.
include_guard(GLOBAL)

macro(kinojgm_require package debian_package)
  find_package(${package} ${ARGN} QUIET)
  if(NOT ${package}_FOUND)
    message(FATAL_ERROR
      "kinojgm: ${package} was not found. On Debian install it with\n"
      "  apt-get install ${debian_package}\n"
      "or run scripts/install-deps.")
  endif()
endmacro()

kinojgm_require(Eigen3 libeigen3-dev 3.4 NO_MODULE)
kinojgm_require(Threads libc6-dev)
kinojgm_require(ccd libccd-dev)
kinojgm_require(fcl libfcl-dev 0.7)
kinojgm_require(NLopt libnlopt-cxx-dev 2.7)
# yaml-cpp reads and writes the PipelineOptions files (src/pipeline/pipeline_yaml.cpp).
# Debian bookworm's 0.7 exports the target `yaml-cpp`; 0.8 renames it yaml-cpp::yaml-cpp.
kinojgm_require(yaml-cpp libyaml-cpp-dev 0.7)
if(TARGET yaml-cpp::yaml-cpp)
  set(KINOJGM_YAML_CPP_TARGET yaml-cpp::yaml-cpp)
else()
  set(KINOJGM_YAML_CPP_TARGET yaml-cpp)
endif()
# Debian ships two NLoptConfig.cmake files (nlopt/ and nlopt_cxx/); whichever is
# found, the C++ API is the header nlopt.hpp from libnlopt-cxx-dev over the C library.
if(TARGET NLopt::nlopt_cxx)
  set(KINOJGM_NLOPT_TARGET NLopt::nlopt_cxx)
else()
  set(KINOJGM_NLOPT_TARGET NLopt::nlopt)
endif()
find_path(KINOJGM_NLOPT_HPP_DIR nlopt.hpp HINTS ${NLOPT_INCLUDE_DIRS})
if(NOT KINOJGM_NLOPT_HPP_DIR)
  message(FATAL_ERROR "kinojgm: the NLopt C++ header nlopt.hpp was not found. On Debian install it with\n"
                      "  apt-get install libnlopt-cxx-dev\nor run scripts/install-deps.")
endif()

# nlohmann-json reads and writes the GP model files (src/gp/json.cpp) and FLIGHT.json
# (src/io/flight_json.cpp). It is
# header-only and private to the compiled part: no installed header includes it,
# so consumers of kinojgm::kinojgm do not need it.
kinojgm_require(nlohmann_json nlohmann-json3-dev 3.10)
