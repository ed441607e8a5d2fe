#pragma once
/// @file
/// The real-time GP predictor: an inducing-point approximation (FITC or DTC) or a
/// subset of data, with O(M) mean and mean gradient and O(M^2) variance, all
/// allocation-free and vectorised.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/gp/gaussian_process.hpp"
#include "kinojgm/gp/inducing_points.hpp"
#include "kinojgm/gp/standardization.hpp"
#include "kinojgm/gp/stationary_kernel.hpp"

namespace kinojgm {

/// Which approximation a SparseGaussianProcess builds on its M support points u.
enum class SparseApproximation {
  /// Fully independent training conditional (Snelson & Ghahramani 2006;
  /// Quinonero-Candela & Rasmussen 2005, Sec. 6): uses all N training points, with
  /// the exact prior variance on the diagonal, Lambda = diag(K_nn - Q_nn) + sigma_n^2 I.
  /// The default: its variance is the most faithful of the three.
  kFitc,
  /// Deterministic training conditional (Seeger et al. 2003; "projected process"),
  /// Lambda = sigma_n^2 I: the SoR mean with a variance that reverts to the prior
  /// far from the data.
  kDtc,
  /// Subset of data: the exact GP on the M selected points only (what
  /// data_driven_mpc deploys, with its distance-maximising selection).
  kSubsetOfData,
};

/// Stable name ("fitc", "dtc", "subset_of_data").
std::string_view toString(SparseApproximation a) noexcept;
/// Parses toString()'s names; kInvalidArgument otherwise.
Result<SparseApproximation> parseSparseApproximation(std::string_view name);

/// Options of SparseGaussianProcess::fit().
struct SparseOptions {
  int num_inducing{20};  ///< M, in [1, SparseGaussianProcess::kMaxInducing].
  InducingSelection selection{InducingSelection::kGreedyVariance};  ///< How the M points are chosen.
  SparseApproximation approximation{SparseApproximation::kFitc};    ///< What is built on them.
  std::uint64_t seed{1};  ///< For the seeded selections.
  /// Jitter added to K_mm, relative to sigma_f^2 (the standard 1e-8 of GPflow/GPyTorch).
  double jitter{1e-8};

  /// kInvalidArgument for M outside [1, kMaxInducing] or a jitter that is not
  /// finite and >= 0.
  Check validate() const;
};

/// Real-time GP predictor over M support points (the paper's GP residual, made
/// cheap enough for every shooting node of an MPC):
///
///     mean(z)     = m_y + s_y sum_j w_j k_s(z, u_j)                   O(M D)
///     variance(z) = s_y^2 (sigma_f^2 - k_s(z)^T P k_s(z))             O(M^2)
///
/// with, for FITC/DTC (Quinonero-Candela & Rasmussen 2005, Eq. (20)-(22)), computed
/// stably through L = chol(K_mm), V = L^-1 K_mn, B = I + V Lambda^-1 V^T:
///     w = L^-T B^-1 V Lambda^-1 y_s,   P = L^-T (I - B^-1) L^-1 = K_mm^-1 - Sigma,
/// and for the subset of data w = (K_mm + sigma_n^2 I)^-1 y_m, P = (K_mm + sigma_n^2 I)^-1.
/// The standardisation is folded into the support points and the weights, and the
/// support set is padded to a multiple of kKernelChunk, so that a query is a few
/// fixed-size vectorised loops with no allocation. Fitting costs O(N M^2).
///
/// With all N training points as support (M = N) FITC and DTC equal the exact GP.
/// variance() is that of the latent f (no observation noise), clamped at 0.
/// Const members are thread-safe.
template <class Kernel>
class SparseGaussianProcess {
 public:
  using KernelType = Kernel;
  /// Largest M: the variance keeps its M kernel values on the stack.
  static constexpr int kMaxInducing = 1024;

  /// An unfitted predictor (mean 0, variance sigma_f^2 of a unit kernel).
  SparseGaussianProcess() = default;

  /// Builds the approximation from a fitted exact GP: its standardised data, kernel,
  /// noise and standardisation. kInvalidArgument for an unfitted GP or bad options
  /// (M larger than N is clipped to N), kNumericalError when K_mm or B is not
  /// positive definite.
  FitReport fit(const GaussianProcess<Kernel>& gp, const SparseOptions& options = SparseOptions());

  /// Builds it from data X (N x D, data units), y (N) with given hyper-parameters
  /// (kernel and noise_sigma in the standardised units of `standardization`),
  /// without any O(N^3) step. Same statuses as above, plus the data checks of
  /// GaussianProcess::fit (empty, NaN, mismatched sizes).
  FitReport fit(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::VectorXd>& y,
                const Kernel& kernel, double noise_sigma, const Standardization& standardization,
                const SparseOptions& options = SparseOptions());

  /// Predictive mean at z (data units). NaN when z has a NaN or infinite entry
  /// (never the prior). O(M D), allocation-free. Precondition: z.size() ==
  /// inputDim() (asserted).
  template <class Z>
  double mean(const Eigen::MatrixBase<Z>& z) const;
  /// Mean and d mean / d z, written to the D entries of dmean_dz (a Vec3, a
  /// VectorXd, or a row or column block of a matrix). O(M D), allocation-free.
  template <class Z, class G>
  double mean(const Eigen::MatrixBase<Z>& z, const Eigen::MatrixBase<G>& dmean_dz) const;
  /// Latent variance at z (data units). O(M^2), allocation-free.
  template <class Z>
  double variance(const Eigen::MatrixBase<Z>& z) const;
  /// Mean and variance sharing one kernel evaluation (both NaN for a non-finite
  /// z). Allocation-free.
  template <class Z>
  double meanAndVariance(const Eigen::MatrixBase<Z>& z, double* variance) const;
  /// Means (and, when `variance` is not null, latent variances) at the rows of Z
  /// (data units). kInvalidArgument when Z has the wrong number of columns, a row
  /// with a NaN or infinite entry (named in the message), or `mean` is null.
  Check predict(const Eigen::Ref<const Eigen::MatrixXd>& Z, Eigen::VectorXd* mean,
                Eigen::VectorXd* variance = nullptr) const;

  /// Installs a state read from a model file (standardised support points M x D,
  /// weights w (M), matrix P (M x M), all in standardised units). kInvalidArgument
  /// (nothing changed) for inconsistent sizes, non-finite values, M outside
  /// [1, kMaxInducing], or a P that is not symmetric.
  Check restore(const Kernel& kernel, double noise_sigma, const Standardization& standardization,
                SparseApproximation approximation, const Eigen::Ref<const Eigen::MatrixXd>& support_standardized,
                const Eigen::Ref<const Eigen::VectorXd>& weights,
                const Eigen::Ref<const Eigen::MatrixXd>& variance_matrix);

  bool fitted() const { return fitted_; }
  int numInducing() const { return m_; }
  int inputDim() const { return kernel_.inputDim(); }
  const Kernel& kernel() const { return kernel_; }
  double noiseSigma() const { return noise_sigma_; }
  /// Observation noise variance in data units, s_y^2 sigma_n^2.
  double noiseVariance() const { return st_.output_scale * st_.output_scale * noise_sigma_ * noise_sigma_; }
  const Standardization& standardization() const { return st_; }
  SparseApproximation approximation() const { return approximation_; }
  /// Support points, standardised (M x D).
  const Eigen::MatrixXd& supportStandardized() const { return Us_; }
  /// Support points in data units (M x D).
  Eigen::MatrixXd supportPoints() const;
  /// Weights w (standardised units, M).
  const Eigen::VectorXd& weights() const { return w_; }
  /// The variance matrix P (standardised units, M x M).
  const Eigen::MatrixXd& varianceMatrix() const { return P_; }
  /// Rows of the training data chosen as support (empty after restore()).
  const std::vector<int>& selectedIndices() const { return selected_; }

 private:
  FitReport fitStandardized(const Eigen::Ref<const Eigen::MatrixXd>& Xs, const Eigen::Ref<const Eigen::VectorXd>& ys,
                            const Kernel& kernel, double noise_sigma, const Standardization& st,
                            const SparseOptions& options);
  void compile();
  template <class Z>
  void kernelValues(const Eigen::MatrixBase<Z>& z, double* k) const;

  Kernel kernel_{};
  double noise_sigma_{1.0};
  Standardization st_{Standardization::identity(1)};
  SparseApproximation approximation_{SparseApproximation::kFitc};
  bool fitted_{false};
  int m_{0};
  int rows_{0};                 // m_ padded to kKernelChunk.
  Eigen::MatrixXd Us_;          // M x D standardised support.
  Eigen::VectorXd w_;           // M.
  Eigen::MatrixXd P_;           // M x M.
  std::vector<int> selected_;
  // Compiled, data-unit form used by the queries.
  Eigen::MatrixXd Usc_;         // rows_ x D scaled support (padding rows 0).
  Eigen::VectorXd a_, b_;       // Query map u = z .* a - b.
  Eigen::VectorXd wd_;          // rows_, s_y w (padding 0).
  Eigen::MatrixXd Pd_;          // rows_ x rows_, s_y^2 P (padding 0).
  double prior_var_{1.0};       // s_y^2 sigma_f^2.
};

}  // namespace kinojgm

#include "kinojgm/gp/sparse_gaussian_process-inl.hpp"
