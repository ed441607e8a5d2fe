# The flight viewer (issue 18): writeFlightHtml() inlines three.js into each flight's
# HTML page. three comes from npm (viewer/package.json, pinned by
# viewer/package-lock.json), installed at configure time into the build tree with
# `npm ci`; viewer/embed.mjs turns it and the viewer's own files into a C++ source at
# build time. Without node and npm (Debian nodejs, npm) the viewer is disabled with a
# message: the library builds the same, and writeFlightHtml() returns kIoError.
include_guard(GLOBAL)

find_program(KINOJGM_NODE_EXECUTABLE node)
find_program(KINOJGM_NPM_EXECUTABLE npm)
option(KINOJGM_VIEWER "Build the 3-D flight viewer (needs node and npm at configure time)" ON)

set(KINOJGM_VIEWER_ENABLED OFF)
if(NOT KINOJGM_VIEWER)
  message(STATUS "kinojgm: the flight viewer is off (KINOJGM_VIEWER=OFF)")
else()
  if(NOT KINOJGM_NODE_EXECUTABLE OR NOT KINOJGM_NPM_EXECUTABLE)
    message(WARNING "kinojgm: the flight viewer is disabled: node or npm was not found "
                    "(apt-get install nodejs npm, or run scripts/install-deps, then reconfigure). "
                    "The library builds without it; writeFlightHtml() reports that it is missing.")
  else()
    set(_npm_dir "${PROJECT_BINARY_DIR}/viewer-npm")
    set(_lock "${PROJECT_SOURCE_DIR}/viewer/package-lock.json")
    set(_stamp "${_npm_dir}/npm-ci.stamp")
    set(_three "${_npm_dir}/node_modules/three")
    # npm ci only when the lock file changed since the last successful install.
    if(NOT EXISTS "${_stamp}" OR "${_lock}" IS_NEWER_THAN "${_stamp}")
      file(MAKE_DIRECTORY "${_npm_dir}")
      file(COPY "${PROJECT_SOURCE_DIR}/viewer/package.json" "${_lock}" DESTINATION "${_npm_dir}")
      message(STATUS "kinojgm: npm ci (three.js for the flight viewer) in ${_npm_dir}")
      execute_process(
        COMMAND "${KINOJGM_NPM_EXECUTABLE}" ci --no-audit --no-fund --prefer-offline
        WORKING_DIRECTORY "${_npm_dir}"
        RESULT_VARIABLE _npm_rc OUTPUT_VARIABLE _npm_out ERROR_VARIABLE _npm_out)
      if(_npm_rc EQUAL 0 AND EXISTS "${_three}/build/three.module.min.js")
        file(TOUCH "${_stamp}")
      else()
        file(REMOVE "${_stamp}")
        message(WARNING "kinojgm: the flight viewer is disabled: `npm ci` failed in ${_npm_dir} "
                        "(no network to registry.npmjs.org?):\n${_npm_out}")
      endif()
    endif()
    if(EXISTS "${_stamp}")
      set(KINOJGM_VIEWER_ENABLED ON)
    endif()
  endif()
endif()

if(KINOJGM_VIEWER_ENABLED)
  set(_gen "${PROJECT_BINARY_DIR}/generated/viewer_assets.cpp")
  add_custom_command(
    OUTPUT "${_gen}"
    COMMAND "${CMAKE_COMMAND}" -E make_directory "${PROJECT_BINARY_DIR}/generated"
    COMMAND "${KINOJGM_NODE_EXECUTABLE}" "${PROJECT_SOURCE_DIR}/viewer/embed.mjs" "${_gen}" "${_three}"
            "${PROJECT_SOURCE_DIR}/viewer"
    DEPENDS "${PROJECT_SOURCE_DIR}/viewer/embed.mjs" "${PROJECT_SOURCE_DIR}/viewer/template.html"
            "${PROJECT_SOURCE_DIR}/viewer/viewer.js" "${_stamp}"
    COMMENT "Inlining three.js and the flight viewer into ${_gen}"
    VERBATIM)
  target_sources(kinojgm PRIVATE "${_gen}")
  set_source_files_properties("${_gen}" PROPERTIES INCLUDE_DIRECTORIES "${PROJECT_SOURCE_DIR}/src/io")
  set_source_files_properties("${PROJECT_SOURCE_DIR}/src/io/flight_html.cpp"
                              PROPERTIES COMPILE_DEFINITIONS KINOJGM_HAVE_VIEWER=1)
  message(STATUS "kinojgm: flight viewer enabled (three.js from ${_three})")
endif()
