#pragma once
/// @file
/// The AVX2+FMA build of RiccatiIpm's per-stage factorisation for the quadrotor MPC's
/// dimensions (NX = 12, NU = 4), with run-time dispatch.
///
/// The library targets baseline x86-64; this kernel lives in its own translation unit
/// (src/mpc/riccati_stage_avx2.cpp, compiled with -mavx2 -mfma on x86-64 GCC/Clang)
/// and is entered only after cpuHasAvx2Fma(). The interface is a non-template function
/// on plain column-major arrays, and that TU includes neither Eigen nor any
/// standard-library header with inline templates, so no template or inline function is
/// instantiated there with AVX2 code that the linker could merge with (and pick over)
/// the baseline copy used elsewhere. No alignment of the arrays is assumed.
/// This header includes nothing, so that the AVX2 TU can include it.

namespace kinojgm {
namespace detail {

/// True when riccatiStage12x4Avx2() holds the AVX2+FMA kernel (its TU was compiled
/// with -mavx2 -mfma on x86-64); false elsewhere.
bool riccatiStageAvx2Compiled();

/// True when the kernel is compiled in and the CPU running the program supports AVX2
/// and FMA (with the operating system saving the 256-bit registers). Cheap: reads
/// flags the C runtime set at start-up.
bool cpuHasAvx2Fma();

/// One stage of the square-root Riccati recursion for NX = 12, NU = 4, the same math
/// as detail::fusedRiccatiStage (riccati_ipm_kernels.hpp) and therefore the same
/// factors as RiccatiIpm's portable factorisation up to rounding:
///
///     [Luu 0; Lxu L] = chol([R + diag(du), S; S', Qs] + W'W),  W = L1'[B A],
///
/// with the first NU pivots required positive and a later pivot below
/// tiny * max(1, |Schur complement diagonal|) giving a zero column (as semiCholesky).
/// All matrices column-major with leading dimension = rows, any alignment:
/// L1 12x12 lower (P_{k+1} = L1 L1'; its strictly upper part must be zero), B 12x4,
/// A 12x12, R 4x4, S 4x12, Qs 12x12 symmetric (only read when need_x), du 4.
/// Outputs: LuuInv 4x4 = Luu^-1 (lower, upper zero); when need_x also Lxu 12x4 and
/// L 12x12 (lower, upper zero); when !need_x (stage 0, x fixed) A, Qs, Lxu and L are
/// not touched and only the input block is factored.
/// False for non-finite data or R + diag(du) + B'P B not positive definite (outputs
/// then unspecified). Call only when cpuHasAvx2Fma() (otherwise returns false at once).
/// About 3.5 k flops; no allocation.
bool riccatiStage12x4Avx2(const double* L1, const double* B, const double* A, const double* R, const double* S,
                          const double* Qs, const double* du, bool need_x, double tiny, double* LuuInv,
                          double* Lxu, double* L);

/// One stage of the backward sweep of RiccatiIpm's Newton solve for NX = 12, NU = 4
/// (the same math as the portable sweep in RiccatiIpmRun::newtonStep, up to rounding):
///
///     h = p1 + L1 L1' rdyn,   y = LuuInv (gr + B' h),   p = gq + A' h - Lxu y,
///
/// with L1 the next stage's factor (12x12 lower, strictly upper part zero), p1 its
/// cost-to-go gradient, and LuuInv (4x4 lower), Lxu (12x4) this stage's factors from
/// riccatiStage12x4Avx2(). p (and gq, A) are only touched when need_p (stage 0 needs
/// y alone). Column-major arrays, any alignment; p may not alias the inputs.
/// Call only when cpuHasAvx2Fma().
void riccatiBackward12x4Avx2(const double* L1, const double* p1, const double* rdyn, const double* gr,
                             const double* gq, const double* A, const double* B, const double* LuuInv,
                             const double* Lxu, bool need_p, double* y, double* p);

/// One stage of the forward sweep, from dx (12) to the next stage's dx1:
///
///     du = -LuuInv' (y + Lxu' dx),   dx1 = rdyn + A dx + B du,
///
/// and when need_dpi also the dynamics multiplier step dpi = p1 + L1 L1' dx1 (L1, p1
/// of the next stage as above). Outputs may not alias the inputs. Call only when
/// cpuHasAvx2Fma().
void riccatiForward12x4Avx2(const double* y, const double* Lxu, const double* LuuInv, const double* dx,
                            const double* rdyn, const double* A, const double* B, const double* L1,
                            const double* p1, bool need_dpi, double* du, double* dx1, double* dpi);

}  // namespace detail
}  // namespace kinojgm
