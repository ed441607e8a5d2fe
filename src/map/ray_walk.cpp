// Run-time dispatch for the AVX2 and AVX-512 ray walks (compiled for baseline x86-64).
#include "kinojgm/map/ray_walk.hpp"

#include "kinojgm/map/voxel_traversal.hpp"

namespace kinojgm {
namespace detail {

static_assert(kDdaNever == (std::int64_t{1} << 62), "ray_walk_lanes.hpp hard-codes kDdaNever");

bool cpuHasAvx2() {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  return walkRaysAvx2Compiled() && __builtin_cpu_supports("avx2");
#else
  return false;
#endif
}

bool cpuHasAvx512() {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  // libgcc's feature detection also checks that the OS saves the ZMM state (XGETBV).
  return walkRaysAvx512Compiled() && __builtin_cpu_supports("avx512f");
#else
  return false;
#endif
}

}  // namespace detail
}  // namespace kinojgm
