# Install rules: headers, the library, the exported targets (namespace kinojgm::) and
# a relocatable package config with a SameMajorVersion version file.
include_guard(GLOBAL)
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(KINOJGM_CMAKE_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/kinojgm")

install(DIRECTORY "${PROJECT_SOURCE_DIR}/include/kinojgm"
        DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}"
        FILES_MATCHING PATTERN "*.hpp")
install(TARGETS kinojgm EXPORT kinojgmTargets
        ARCHIVE DESTINATION "${CMAKE_INSTALL_LIBDIR}"
        LIBRARY DESTINATION "${CMAKE_INSTALL_LIBDIR}"
        RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}"
        INCLUDES DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}")
install(EXPORT kinojgmTargets
        NAMESPACE kinojgm::
        DESTINATION "${KINOJGM_CMAKE_DIR}")

configure_package_config_file(
  "${PROJECT_SOURCE_DIR}/cmake/kinojgmConfig.cmake.in"
  "${PROJECT_BINARY_DIR}/kinojgmConfig.cmake"
  INSTALL_DESTINATION "${KINOJGM_CMAKE_DIR}")
write_basic_package_version_file(
  "${PROJECT_BINARY_DIR}/kinojgmConfigVersion.cmake"
  VERSION ${PROJECT_VERSION}
  COMPATIBILITY SameMajorVersion)
install(FILES "${PROJECT_BINARY_DIR}/kinojgmConfig.cmake"
              "${PROJECT_BINARY_DIR}/kinojgmConfigVersion.cmake"
        DESTINATION "${KINOJGM_CMAKE_DIR}")

# The PipelineOptions preset files (configs/*.yaml, pipeline/pipeline_yaml.hpp): installed
# to <prefix>/share/kinojgm/configs, and copied to <build>/configs so that programs run
# from the build tree find them at the same place relative to the tree.
set(KINOJGM_CONFIGS_INSTALL_DIR "${CMAKE_INSTALL_DATADIR}/kinojgm/configs")
file(GLOB KINOJGM_CONFIG_FILES CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/configs/*.yaml")
install(FILES ${KINOJGM_CONFIG_FILES} DESTINATION "${KINOJGM_CONFIGS_INSTALL_DIR}")
foreach(config IN LISTS KINOJGM_CONFIG_FILES)
  get_filename_component(config_name "${config}" NAME)
  configure_file("${config}" "${PROJECT_BINARY_DIR}/configs/${config_name}" COPYONLY)
endforeach()
