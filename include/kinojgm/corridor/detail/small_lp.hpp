#pragma once
/// @file
/// A dense linear program in 1 to 4 variables: Seidel's incremental algorithm
/// (R. Seidel, "Small-dimensional linear programming and convex hulls made easy",
/// Discrete Comput. Geom. 1991), deterministic (constraints in the given order).
/// The corridor module uses it for redundant faces, Chebyshev balls and
/// intersection tests. Internal: not part of the public API.

namespace kinojgm {
namespace detail {

/// Outcome of maximizeSmallLp().
enum class SmallLpStatus { kOptimal, kInfeasible };

/// Most rows maximizeSmallLp() accepts.
inline constexpr int kSmallLpMaxRows = 96;
/// Row stride of the constraint matrix (the largest dimension).
inline constexpr int kSmallLpStride = 4;

/// Maximises c'x subject to a_i'x <= b_i (i < n) and |x_j| <= bound for every j.
///
/// `A` holds the rows with stride kSmallLpStride (row i at A + i * 4, its first d
/// entries used), `d` in 1..4, `n` in 0..kSmallLpMaxRows, bound > 0. On kOptimal,
/// x[0..d) is a maximiser (one of them when it is not unique). Feasibility is tested
/// with an absolute-and-relative tolerance of about 1e-9, so a constraint can be
/// violated by that much. Worst case O(d! n); no heap allocation (about 4 KB of
/// stack per dimension).
SmallLpStatus maximizeSmallLp(int d, const double* c, const double* A, const double* b, int n, double bound,
                              double* x);

}  // namespace detail
}  // namespace kinojgm
