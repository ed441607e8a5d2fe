// The explicit instantiations declared in searchers.hpp.
#include "searchers.hpp"

namespace kinojgm {
template class KinoJss<VoxelMap>;
template class KinoRs<VoxelMap>;
}  // namespace kinojgm
