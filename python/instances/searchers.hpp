#pragma once
// The searchers on VoxelMap that the Python module and its C++ reference
// (python/tests/reference.cpp) share: declared here, instantiated once in
// searchers.cpp, which both link. So the Python and the C++ side of
// benchmarks/binding_overhead.py run the same machine code for the search (one
// object file, compiled like the library: -O3 -fPIC, no LTO), and what the benchmark
// measures is the binding, not two compilations of the template in different
// translation units.
#include "kinojgm/map/voxel_map.hpp"
#include "kinojgm/search/kino_jss.hpp"
#include "kinojgm/search/kino_rs.hpp"

namespace kinojgm {
extern template class KinoJss<VoxelMap>;
extern template class KinoRs<VoxelMap>;
}  // namespace kinojgm
