# Runs as `cmake -P`: stage-install the already built kinojgm, then build and run the
# consumer project against the staged prefix only.
foreach(var KINOJGM_BINARY_DIR KINOJGM_CONSUMER_SOURCE_DIR KINOJGM_STAGE_DIR KINOJGM_CONSUMER_BINARY_DIR)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "run_consumer_test.cmake: ${var} is not set")
  endif()
endforeach()
if(NOT KINOJGM_BUILD_TYPE)
  set(KINOJGM_BUILD_TYPE Release)
endif()

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "command failed (${rc}): ${ARGN}")
  endif()
endfunction()

# A sanitized kinojgm (KINOJGM_SANITIZE) is a static library compiled with
# -fsanitize: its consumer must link the sanitizer runtimes too. The flags are not
# part of the exported target on purpose (they must never leak into a user's build).
set(consumer_flags "")
if(KINOJGM_CONSUMER_SANITIZE)
  set(consumer_flags "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined")
endif()

file(REMOVE_RECURSE "${KINOJGM_STAGE_DIR}" "${KINOJGM_CONSUMER_BINARY_DIR}")
run(${CMAKE_COMMAND} --install "${KINOJGM_BINARY_DIR}" --prefix "${KINOJGM_STAGE_DIR}" --config ${KINOJGM_BUILD_TYPE})
run(${CMAKE_COMMAND} -S "${KINOJGM_CONSUMER_SOURCE_DIR}" -B "${KINOJGM_CONSUMER_BINARY_DIR}"
    -DCMAKE_BUILD_TYPE=${KINOJGM_BUILD_TYPE} "-DCMAKE_PREFIX_PATH=${KINOJGM_STAGE_DIR}" ${consumer_flags})
run(${CMAKE_COMMAND} --build "${KINOJGM_CONSUMER_BINARY_DIR}" --config ${KINOJGM_BUILD_TYPE})
run("${KINOJGM_CONSUMER_BINARY_DIR}/consumer")
