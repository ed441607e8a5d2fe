// Run-time dispatch for the AVX2 ray walk (compiled for baseline x86-64).
#include "kinojgm/map/ray_walk.hpp"

#include "kinojgm/map/voxel_traversal.hpp"

namespace kinojgm {
namespace detail {

static_assert(kDdaNever == (std::int64_t{1} << 62), "ray_walk_avx2.cpp hard-codes kDdaNever");

bool cpuHasAvx2() {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  return walkRaysAvx2Compiled() && __builtin_cpu_supports("avx2");
#else
  return false;
#endif
}

}  // namespace detail
}  // namespace kinojgm
