#pragma once
#include <vector>

#include "muslin/common/fields.hpp"
#include "muslin/common/parallel.hpp"
#include "muslin/linalg/preconditioners.hpp"
#include "muslin/linalg/stencil_couplings.hpp"

namespace muslin {

#define MUSLIN_PCG_SETTINGS_FIELDS(X)                                                    \
    X(double, tolerance, 1e-4, "stop when ||r|| <= tolerance * ||S b||, in (0, 1)")      \
    X(int, max_iterations, 1000, "iteration cap of one solve (at least 1)")

struct PcgSettings {
    MUSLIN_FIELDS(PcgSettings, MUSLIN_PCG_SETTINGS_FIELDS)
};

/// Outcome of a solve, returned as status (not thrown): the caller decides what to do.
struct PcgResult {
    int iterations = 0;
    double relative_residual = 0.0;
    bool converged = false;
};

/// Per-phase seconds accumulated by pcg() (the paper's names, sec. 6.2).
struct PcgTimers {
    double spmv = 0.0, pc_apply = 0.0, vector_ops = 0.0;
};

/// Inverts the preconditioner's diagonal blocks, in parallel over parts.
template <typename Real>
void setup_preconditioner(SsorSplitting<Real>& M, const PartitionedMatrix<Real>& A, const Parallelism& par);

/// z = M^-1 r = (D~ + U)^-1 D~ (D~ + L)^-1 r, the preconditioner that pcg() applies implicitly
/// through the split form, with the same sweep kernels (tests: symmetric, positive, equal to a
/// dense reference).  Part-local kinds run their parts in parallel.
template <typename Real>
void apply_ssor_inverse(const SsorSplitting<Real>& M, const PartitionedMatrix<Real>& A, const VecX& r, VecX& z,
                        const std::vector<char>& free_mask, const Parallelism& par);

/// Preconditioned conjugate gradients over a domain decomposition (paper sec. 4) with Baraff-Witkin
/// constraint filtering: solves A x = b on the free vertices (free_mask[i] != 0, solver order)
/// while constrained vertices keep the value x has on entry; x is also the initial guess.  The
/// preconditioner is applied in split form (Eisenstat's trick, see SsorSplitting), and the solve
/// stops when r^T M^-1 r <= tolerance^2 (S b)^T M^-1 (S b) (Baraff & Witkin's criterion); the
/// reported residual is the true ||S (b - A x)|| / ||S b||.
///
/// One parallel region for the whole solve: each thread owns a contiguous range of parts and does
/// the solves, products and vector updates on their rows; dot products are summed per part and then
/// over parts in part order, so the iterates are bit-identical for any thread count.
/// With `couplings` (may be null) the operator is A + C (stencil_couplings.hpp) while M is built
/// from A alone.
template <typename Real>
PcgResult pcg(const PartitionedMatrix<Real>& A, const SsorSplitting<Real>& M, const VecX& b, VecX& x,
              const std::vector<char>& free_mask, const PcgSettings& settings, const Parallelism& par,
              PcgTimers& timers, const StencilCouplings* couplings = nullptr);

/// A symmetric positive definite preconditioner applied in standard form, z = M^-1 r, by a whole
/// team (every thread calls apply; it synchronises inside as it needs).  Rows outside a thread's
/// parts may be read only after a barrier; on return each thread's parts' rows of z are written
/// and the caller synchronises before reading other parts' rows.
class TeamPreconditioner {
public:
    virtual ~TeamPreconditioner() = default;
    virtual void apply(const Team& team, const VecX& r, VecX& z) const = 0;
    /// The parts it splits among the team (the matrix's METIS parts).
    virtual Index num_parts() const = 0;
};

/// Preconditioned conjugate gradients with a general SPD preconditioner in standard form
/// (z = M^-1 r), the same conventions as pcg(): Baraff-Witkin filtering (constrained vertices keep
/// x's entry value; x is the initial guess), one team for the whole solve, per-part partial sums
/// reduced in part order (bit-identical for any thread count).  CG stops when the recurrence
/// residual meets ||r|| <= tolerance ||S b||; "converged" means the true residual ||S (b - A x)||
/// does, and CG restarts from the true residual (target tightened by the miss) when they disagree.
/// `couplings` as for pcg().
template <typename Real>
PcgResult pcg_preconditioned(const PartitionedMatrix<Real>& A, const TeamPreconditioner& M, const VecX& b, VecX& x,
                             const std::vector<char>& free_mask, const PcgSettings& settings, const Parallelism& par,
                             PcgTimers& timers, const StencilCouplings* couplings = nullptr);

}  // namespace muslin
