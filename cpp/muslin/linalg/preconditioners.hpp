#pragma once
#include <atomic>
#include <string>
#include <vector>

#include "muslin/linalg/block_inverse.hpp"
#include "muslin/linalg/partitioned_matrix.hpp"

namespace muslin {

enum class PreconditionerKind {
    block_jacobi,     ///< M = D (3x3 diagonal blocks)
    partitioned_ssor, ///< block SSOR on each part's Aloc, Aext dropped (paper sec. 4.3): parallel
    global_ssor,      ///< block SSOR on the whole matrix: serial, for comparison
    amg,              ///< smoothed-aggregation multigrid V-cycle (amg.hpp), part-local aggregates
};

PreconditionerKind preconditioner_from_name(const std::string& name);
std::string preconditioner_name(PreconditionerKind kind);

/// Symmetric block SSOR preconditioners in split form, for PCG with Eisenstat's trick (1981).
///
/// With D~ = D / w the matrix is split as A = (D~ + L) + (D~ + U) + (D - 2 D~) + E, where L, U are
/// the strictly lower / upper blocks handled by triangular solves and E the blocks handled by an
/// explicit product:
///   partitioned SSOR: L, U inside each part's Aloc;  E = Aext               (parts in parallel)
///   global SSOR:      L, U over the whole matrix;    E = 0                  (serial sweeps)
///   block Jacobi:     L = U = 0;                     E = every off-diagonal block (w = 1)
/// and M = (D~ + L) D~^-1 (D~ + U) (up to a scalar that does not change the iterates).  CG runs on
/// A^ = (D~ + L)^-1 A (D~ + U)^-1 with inner preconditioner D~^-1, and
///     A^ p = t + (D~ + L)^-1 (p + (D - 2 D~) t + E t),    t = (D~ + U)^-1 p,
/// so an iteration costs one backward and one forward solve plus the E product: about one SpMV,
/// instead of an SpMV plus two triangular sweeps.  Constrained (pinned) vertices are kept at zero
/// in every solve, which is SSOR of the constrained system's free block.
template <typename Real>
class SsorSplitting final {
public:
    SsorSplitting(PreconditionerKind kind, double omega);

    PreconditionerKind kind() const { return m_kind; }
    double omega() const { return m_omega; }
    /// Triangular solves run per part (true) or over the whole matrix on one thread (false).
    bool part_local() const { return m_kind != PreconditionerKind::global_ssor; }

    /// Sizes the storage for A (serial; before the parallel setup_part calls).
    void prepare(const PartitionedMatrix<Real>& A) {
        m_dtilde_inverse.resize(A.num_rows());
        m_non_spd_row = -1;
    }
    /// Inverts part p's diagonal blocks: D~^-1 = w D^-1.  A block that is not SPD (relative to its
    /// own scale, see invert_spd_block) is recorded, never silently replaced.
    void setup_part(const PartitionedMatrix<Real>& A, Index p);
    /// After setup: throws NonSpdBlockError naming the lowest solver row whose block was not SPD.
    void throw_if_not_spd() const;

    /// out = (D~ + U)^-1 in on rows [begin, end), zero on constrained rows.
    void backward_solve(const PartitionedMatrix<Real>& A, Index begin, Index end, const VecX& in, VecX& out,
                        const std::vector<char>& free_mask) const;
    /// out = (D~ + L)^-1 in on rows [begin, end), zero on constrained rows.
    void forward_solve(const PartitionedMatrix<Real>& A, Index begin, Index end, const VecX& in, VecX& out,
                       const std::vector<char>& free_mask) const;
    /// y_i = p_i + (D - 2 D~) t_i + (E t)_i on part p's rows.
    void add_explicit_part(const PartitionedMatrix<Real>& A, Index p, const VecX& p_hat, const VecX& t, VecX& y) const;
    /// y_i = D~ x_i
    void scale_by_dtilde(const PartitionedMatrix<Real>& A, Index begin, Index end, const VecX& x, VecX& y) const;

private:
    PreconditionerKind m_kind;
    double m_omega;
    std::vector<Mat3> m_dtilde_inverse;
    std::atomic<Index> m_non_spd_row{-1};
};

}  // namespace muslin
