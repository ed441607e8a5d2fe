#include "kinojgm/gp/inducing_points.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

namespace kinojgm {

std::string_view toString(InducingSelection s) noexcept {
  switch (s) {
    case InducingSelection::kGreedyVariance: return "greedy_variance";
    case InducingSelection::kKMeansPlusPlus: return "kmeans++";
    case InducingSelection::kDistanceMaximizing: return "distance_maximizing";
    case InducingSelection::kRandom: return "random";
  }
  return "unknown";
}

Result<InducingSelection> parseInducingSelection(std::string_view name) {
  for (InducingSelection s : {InducingSelection::kGreedyVariance, InducingSelection::kKMeansPlusPlus,
                              InducingSelection::kDistanceMaximizing, InducingSelection::kRandom})
    if (name == toString(s)) return s;
  return Error(Status::kInvalidArgument, "unknown inducing-point selection '" + std::string(name) + "'");
}

namespace {
// Squared distance of every row of U to its nearest chosen row, updated in place.
void updateNearest(const Eigen::Ref<const Eigen::MatrixXd>& U, int c, Eigen::VectorXd* d2) {
  for (Eigen::Index i = 0; i < U.rows(); ++i) (*d2)(i) = std::min((*d2)(i), (U.row(i) - U.row(c)).squaredNorm());
}

// Farthest-point sampling continuing from `chosen` until m points or no point is
// at a positive distance.
void farthestPoints(const Eigen::Ref<const Eigen::MatrixXd>& U, int m, std::vector<int>* chosen) {
  const Eigen::Index n = U.rows();
  Eigen::VectorXd d2 = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  for (int c : *chosen) updateNearest(U, c, &d2);
  while (static_cast<int>(chosen->size()) < m) {
    Eigen::Index best = 0;
    const double r = d2.maxCoeff(&best);
    if (!(r > 0.0)) break;
    chosen->push_back(static_cast<int>(best));
    updateNearest(U, static_cast<int>(best), &d2);
  }
}
}  // namespace

std::vector<int> selectKMeansPlusPlus(const Eigen::Ref<const Eigen::MatrixXd>& U, int m, std::uint64_t seed) {
  const int n = static_cast<int>(U.rows());
  m = std::min(m, n);
  std::vector<int> chosen;
  if (m <= 0) return chosen;
  Rng rng(seed);
  chosen.push_back(static_cast<int>(rng.uniformIndex(static_cast<std::uint64_t>(n))));
  Eigen::VectorXd d2 = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  updateNearest(U, chosen.back(), &d2);
  while (static_cast<int>(chosen.size()) < m) {
    const double total = d2.sum();
    if (!(total > 0.0)) break;
    double r = rng.uniform() * total;
    int pick = -1;
    for (int i = 0; i < n; ++i) {
      if (d2(i) <= 0.0) continue;
      pick = i;  // The last positive entry absorbs rounding at the end.
      r -= d2(i);
      if (r < 0.0) break;
    }
    chosen.push_back(pick);
    updateNearest(U, pick, &d2);
  }
  return chosen;
}

std::vector<int> selectDistanceMaximizing(const Eigen::Ref<const Eigen::MatrixXd>& U, int m) {
  const int n = static_cast<int>(U.rows());
  m = std::min(m, n);
  std::vector<int> chosen;
  if (m <= 0) return chosen;
  if (U.cols() == 1) {
    // data_driven_mpc's 1-D rule: a histogram with m bins, the point nearest each
    // non-empty bin's median.
    const double lo = U.col(0).minCoeff();
    const double hi = U.col(0).maxCoeff();
    // The bin index is clamped in floating point before the cast, which is undefined
    // for a NaN or an out-of-range value; halved values keep a range such as
    // [-1e308, 1e308] from overflowing to inf (and inf / inf to NaN).
    const bool finite_range = std::isfinite(hi - lo);
    const double width = finite_range ? (hi - lo) / m : (0.5 * hi - 0.5 * lo) / m;
    std::vector<std::vector<int>> bins(m);
    for (int i = 0; i < n; ++i) {
      const double offset = finite_range ? U(i, 0) - lo : 0.5 * U(i, 0) - 0.5 * lo;
      const double t = width > 0.0 ? offset / width : 0.0;
      const int b = t >= 0.0 ? static_cast<int>(std::min(t, static_cast<double>(m - 1))) : 0;
      bins[static_cast<std::size_t>(b)].push_back(i);
    }
    for (auto& bin : bins) {
      if (bin.empty()) continue;
      std::sort(bin.begin(), bin.end(), [&](int a, int b) { return U(a, 0) < U(b, 0) || (U(a, 0) == U(b, 0) && a < b); });
      const std::size_t k = bin.size();
      const double median = (k % 2 == 1) ? U(bin[k / 2], 0) : 0.5 * (U(bin[k / 2 - 1], 0) + U(bin[k / 2], 0));
      int best = bin[0];
      for (int i : bin)
        if (std::abs(U(i, 0) - median) < std::abs(U(best, 0) - median)) best = i;
      if (std::find_if(chosen.begin(), chosen.end(), [&](int c) { return U(c, 0) == U(best, 0); }) == chosen.end())
        chosen.push_back(best);
    }
  } else {
    const Eigen::RowVectorXd centre = U.colwise().mean();
    Eigen::Index first = 0;
    (U.rowwise() - centre).rowwise().squaredNorm().minCoeff(&first);
    chosen.push_back(static_cast<int>(first));
  }
  farthestPoints(U, m, &chosen);
  return chosen;
}

std::vector<int> selectRandom(int n, int m, std::uint64_t seed) {
  m = std::clamp(m, 0, std::max(n, 0));
  std::vector<int> idx(std::max(n, 0));
  std::iota(idx.begin(), idx.end(), 0);
  Rng rng(seed);
  for (int i = 0; i < m; ++i) {
    const int j = i + static_cast<int>(rng.uniformIndex(static_cast<std::uint64_t>(n - i)));
    std::swap(idx[i], idx[j]);
  }
  idx.resize(m);
  return idx;
}

}  // namespace kinojgm
