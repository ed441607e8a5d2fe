# Project-only compile options. kinojgm_project_options is linked PRIVATE (and only
# inside BUILD_INTERFACE) so that none of these flags reach consumers.
include_guard(GLOBAL)

add_library(kinojgm_project_options INTERFACE)
target_compile_options(kinojgm_project_options INTERFACE -Wall -Wextra -Wpedantic)
if(KINOJGM_WERROR)
  target_compile_options(kinojgm_project_options INTERFACE -Werror)
endif()
# KINOJGM_SANITIZE: AddressSanitizer + UndefinedBehaviorSanitizer, every finding fatal.
# float-cast-overflow (a NaN or out-of-range double cast to an integer) is named
# explicitly: gcc's -fsanitize=undefined does not include it, and clang's does only
# in some versions. With gcc, float-cast-overflow is still recoverable, so
# -fno-sanitize-recover=all makes it fatal on both compilers.
if(KINOJGM_SANITIZE)
  set(KINOJGM_SANITIZE_FLAGS -fsanitize=address,undefined,float-cast-overflow)
  target_compile_options(kinojgm_project_options INTERFACE
    ${KINOJGM_SANITIZE_FLAGS} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(kinojgm_project_options INTERFACE ${KINOJGM_SANITIZE_FLAGS})
endif()
