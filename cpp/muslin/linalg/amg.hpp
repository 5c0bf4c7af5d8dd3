#pragma once
#include <Eigen/Cholesky>
#include <memory>
#include <vector>

#include "muslin/common/parallel.hpp"
#include "muslin/linalg/amg_aggregation.hpp"
#include "muslin/linalg/partitioned_matrix.hpp"
#include "muslin/linalg/pcg.hpp"

namespace muslin {

/// One level's operator: symmetric 3x3-block matrix with both triangles stored, rows grouped by the
/// METIS part (the parts of the fine level; aggregates never cross them).  Row i holds its
/// in-part blocks [row_begin[i], loc_end[i]) (the diagonal first: Aloc) then its blocks to other
/// parts [loc_end[i], row_begin[i + 1]) (Aext), columns ascending within each group.
template <typename Real>
struct AmgLevelMatrix {
    Index num_rows = 0;
    std::vector<Index> part_begin;  ///< block rows of part p: [part_begin[p], part_begin[p + 1])
    std::vector<Index> row_begin, loc_end, cols;
    std::vector<Real> values;        ///< 9 per block, row-major
    Index num_parts() const { return static_cast<Index>(part_begin.size()) - 1; }
    Index num_blocks() const { return static_cast<Index>(cols.size()); }
    /// r_i = b_i - (A x)_i on rows [begin, end).
    void residual_rows(Index begin, Index end, const VecX& b, const VecX& x, VecX& r) const;
    Eigen::MatrixXd to_dense() const;
};

/// Block CRS of a prolongator (fine block rows x coarse block rows, 3x3 blocks) or of its transpose;
/// columns ascending in each row.
template <typename Real>
struct AmgBlockCsr {
    std::vector<Index> row_begin, cols;
    std::vector<Real> values;
    Index num_rows() const { return static_cast<Index>(row_begin.size()) - 1; }
    /// y_i += sum_j B_ij x_j on rows [begin, end).
    void multiply_add_rows(Index begin, Index end, const VecX& x, VecX& y) const;
    Eigen::MatrixXd to_dense(Index num_cols) const;
};

enum class AmgSmoother {
    gauss_seidel,  ///< l1 block Gauss-Seidel per part: forward sweeps before, backward after
    chebyshev,     ///< Chebyshev polynomial in D^-1 A (block Jacobi D), the same before and after
};

struct AmgSettings {
    double strength_threshold = 0.02;  ///< theta of the symmetric Frobenius-norm strength test
    AmgSmoother smoother = AmgSmoother::gauss_seidel;
    int chebyshev_degree = 2;          ///< polynomial degree (matrix products) per smoothing step
    int max_levels = 10;
    Index coarse_dofs = 200;           ///< a level with at most this many dofs is solved directly
    int sweeps = 1;                    ///< pre- (forward) and post- (backward) Gauss-Seidel sweeps
    int power_iterations = 20;         ///< for rho(D^-1 A) in omega = 4 / (3 rho)
    /// Smooth the prolongator with the strong couplings only (the strength test of the aggregation):
    /// the bending stencils' second ring, 1e-5 of the membrane's couplings, would otherwise widen
    /// every prolongator row and every coarse operator (see AmgPreconditioner).
    bool filtered_smoothing = true;
    /// Build the whole hierarchy (fine smoother, fine residuals, the first Galerkin product) on the
    /// filtered fine matrix A^F rather than A^: the couplings that fail the strength test are dropped
    /// and each one's Frobenius norm lumped onto both diagonals, so A^F >= A^ stays SPD.  The CG still
    /// multiplies by the true matrix; M^-1 is an SPD V-cycle of a spectrally close operator whose
    /// blocks per row are the strong stencil only (see AmgPreconditioner).
    bool filtered_operator = true;
    /// Relative strength below which filtered_operator drops a coupling (negative: strength_threshold).
    /// Far below the aggregation's threshold: a dropped bending coupling B = b I (second ring, b > 0)
    /// lumped onto both diagonals adds b |u_i - u_j|^2, a membrane-like energy that bending's own
    /// (zero on linear fields) does not have; against the bending of a slack region it grows as 1/h^2.
    /// Dropping everything below 0.02 took a pinned sheet (dt 1/120) from 17 CG iterations at 4k
    /// vertices to 72 at 64k; below 5e-5, 17 to 25, at the same V-cycle cost on the demo and the
    /// dress and 29 instead of 39 iterations on the ribbon (docs/benchmarks.md, "AMG iterations
    /// under refinement").
    double filter_threshold = 5e-5;
    /// Coarse corrections per level visit: 1 is the V-cycle, 2 the W-cycle (each level below the
    /// first coarse one is iterated twice, x += B_c (b_c - A_c x), so M^-1 stays symmetric).
    int cycle_index = 1;
    /// omega = prolongator_weight / rho(D^-1 A) in the prolongator smoothing (4/3 is Vanek's).
    double prolongator_weight = 4.0 / 3.0;
    /// Near-nullspace: translations and rotations per aggregate (true) or translations only.
    bool rotations = true;
};

/// Smoothed-aggregation algebraic multigrid (Vanek, Mandel & Brezina 1996) for the constraint-
/// filtered cloth system, as a CG preconditioner (Tamstorf, Jones & McCormick 2015):
///
/// * prefiltering: the hierarchy is built from A^ = S A S + (I - S) (S zeroes constrained
///   vertices), so it sees the constrained system; apply() returns z = S M^-1 S r;
/// * aggregation of 3x3 blocks (fine level) or coarse nodes on the matrix graph with a symmetric
///   Frobenius-norm strength test, never across a METIS part (see aggregate_nodes);
/// * near-nullspace: the six rigid modes per vertex (translations, rotations about the aggregate's
///   centroid scaled by its radius) of the positions given at setup, zero on constrained vertices;
///   tentative prolongator by a column-pivoted Householder QR per aggregate: B_agg = Q R with only
///   the numerically independent columns kept (an aggregate of one vertex has 3, of two 5); the
///   coarse near-nullspace is R, so P_tent B_coarse = B_fine exactly;
/// * each coarse node (aggregate) carries 6 dofs stored as two 3x3-block rows ("translation" and
///   "rotation" halves): every level uses the same 3x3-block kernels; the dofs of a rank-deficient
///   aggregate that have no column are zero in P and identity on the coarse diagonal (decoupled);
/// * Jacobi-smoothed prolongator P = (I - omega D^-1 A^F) P_tent, D the 3x3 block diagonal, A^F
///   the filtered matrix (settings.filtered_smoothing): A^ with the couplings that fail the strength
///   test lumped onto the diagonal (Vanek, Mandel & Brezina 1996) -- the bending stencils' second
///   ring, whose blocks are ~1e-5 of the membrane's, otherwise widens every row of P and doubles
///   the first coarse operator's blocks for no fewer iterations;
///   omega = 4 / (3 rho), rho(D^-1 A^) from a fixed number of deterministic power iterations;
///   Galerkin coarse operator P^T A^ P; Cholesky (dense, Eigen) of the coarsest level;
/// * filtered fine operator (settings.filtered_operator, with the Gauss-Seidel smoother): the
///   hierarchy is built on A^F = A^ without its weak filterable couplings (the constructor's
///   `filterable` blocks: the simulator passes the bending stencils' second ring, never a mesh edge
///   or a seam), each lumped as a multiple of the identity onto both diagonals so that
///   A^F >= A^ (see set_fine_values); only couplings weaker than settings.filter_threshold (5e-5,
///   not the aggregation's 0.02: a lump stiffens smooth bending modes by a factor growing as
///   1/h^2).  That ring is three quarters of A^'s blocks; without it a V-cycle costs about half
///   (docs/benchmarks.md, "Filtered fine operator", "AMG iterations under refinement").  CG's own products
///   use the true matrix; smoothing A^F but correcting with A^'s coarse levels instead doubled the
///   ribbon's iterations, and filtering a seam's springs too kept a sewn skirt from closing;
/// * V-cycle: `sweeps` forward block Gauss-Seidel sweeps per part before the coarse correction,
///   the same number of backward sweeps after it (the adjoint), so M^-1 is symmetric.  Blocks to
///   other parts are not in the sweep (the parts run in parallel); to keep the smoother convergent
///   whatever their size, an interface row's diagonal block gets 1/2 sum_j |A_ij| over its
///   external blocks, |B| = (B B^T)^(1/2) (a block form of the l1 smoother of Baker, Falgout,
///   Kolev & Yang 2011), which makes M + M^T - A >= D positive definite and the V-cycle SPD;
/// * or (AmgSmoother::chebyshev) a Chebyshev polynomial p in D^-1 A, D the block diagonal, on
///   [1.1 rho / 30, 1.1 rho] (rho from the power iterations, raised by 10%), the same polynomial
///   before and after: x += p(D^-1 A) D^-1 (b - A x) is symmetric, so the V-cycle is; it reads
///   other parts' rows (no part-local sweep), so every product needs a barrier;
/// * setup reuse: the constructor is the structure setup (once per mesh and constraint set):
///   aggregates on every level (from the first matrix's strengths), P_tent from the positions, and
///   the block patterns of P, A^ P, R = P^T and every coarse operator, by symbolic products.
///   refresh_values(A) recomputes only values (A^, rho and omega, P, R, the Galerkin products, the
///   smoothers, the coarsest Cholesky) for a matrix with the same pattern, row by row over parts in
///   parallel.  Positions and the free mask stay those of the setup: a new pin set needs a new setup.
///   Which refresh schedule pays (every step, every k steps, when iterations rise) is the caller's
///   policy; refresh costs a few CG iterations' worth (see the measurements in the closing note).
///
/// Matrices are stored in `Real` on every level; vectors are double, every row is computed in a
/// fixed order and the coarsest solve runs on one thread, so results do not depend on the thread count.
template <typename Real>
class AmgPreconditioner final : public TeamPreconditioner {
public:
    /// `positions_solver`: vertex positions in solver order (n x 3).
    /// `filterable`: per block of A's pattern, whether settings.filtered_operator may drop it (null:
    /// every block).
    AmgPreconditioner(const PartitionedMatrix<Real>& A, const std::vector<char>& free_mask,
                      const MatX3& positions_solver, const AmgSettings& settings = {}, const Parallelism& par = {},
                      const std::vector<char>* filterable = nullptr);

    /// New values for a matrix with the pattern given at setup; aggregates and patterns are kept.
    /// Rows run in parallel over parts, each computed in a fixed order (thread-count independent).
    /// reuse_spectral_radius: keep each level's rho(D^-1 A) (and so omega) from the last refresh instead
    /// of re-estimating it (its power iterations are a quarter of a refresh), for a matrix close to
    /// that one (a later substep of the same frame).
    void refresh_values(const PartitionedMatrix<Real>& A, const Parallelism& par = {}, bool reuse_spectral_radius = false);
    /// New values on the fine level only (its operator and smoother); the prolongators and coarse
    /// operators stay those of the last refresh_values.  M^-1 stays symmetric; the coarse correction
    /// is that of a nearby matrix (same pattern, an earlier step).
    void refresh_fine_values(const PartitionedMatrix<Real>& A, const Parallelism& par = {});

    /// z = S M^-1 S r, by the team (every thread of it must call; barriers inside).  Uses the
    /// preconditioner's work vectors: one apply at a time.
    void apply(const Team& team, const VecX& r, VecX& z) const override;
    Index num_parts() const override { return m_num_parts; }

    int num_levels() const { return static_cast<int>(m_levels.size()); }
    const AmgLevelMatrix<Real>& level_matrix(int l) const { return m_levels[l].A; }

    /// Aggregate of each node of level l (< num_levels - 1), -1 for constrained nodes; part ranges.
    const AmgAggregation& aggregation(int l) const { return m_levels[l].aggregation; }
    /// Near-nullspace of level l (3 * rows x 6).
    const Eigen::MatrixXd& near_nullspace(int l) const { return m_levels[l].B; }
    /// Dense tentative / smoothed prolongator from level l + 1 to level l (tests).
    Eigen::MatrixXd tentative_prolongator(int l) const { return m_levels[l].T.to_dense(3 * m_levels[l + 1].A.num_rows); }
    Eigen::MatrixXd prolongator(int l) const { return m_levels[l].P.to_dense(3 * m_levels[l + 1].A.num_rows); }
    double omega(int l) const { return m_levels[l].omega; }
    const AmgSettings& settings() const { return m_settings; }

private:
    struct Level {
        AmgLevelMatrix<Real> A;
        Index rows_per_node = 1;
        AmgAggregation aggregation;
        Eigen::MatrixXd B;                    ///< near-nullspace, 3 * rows x 6
        std::vector<char> coarse_dof_active;  ///< per dof of level l + 1: has a column in T
        AmgBlockCsr<double> T, P, AP;         ///< tentative, smoothed prolongator, A^ P (setup)
        std::vector<Index> r_slot_of_p;       ///< where P's block s lands (transposed) in R
        AmgBlockCsr<Real> P_blocks, R_blocks; ///< P and P^T for the cycle
        std::vector<Index> transpose_slot;    ///< slot of block (j, i) for the block (i, j) of A
        std::vector<char> smoothing_block;    ///< per block of A: used in P's smoothing (strong, or all)
        std::vector<Mat3> smoother_inverse;   ///< (A_ii + 1/2 sum_ext |A_ij|)^-1
        std::vector<Mat3> l1_term;            ///< 1/2 sum_ext |A_ij| (zero on interior rows)
        std::vector<Mat3> diagonal_inverse;   ///< A_ii^-1 (Chebyshev)
        double omega = 0.0, rho = 1.0;        ///< omega = 4 / (3 rho), rho ~ rho(D^-1 A)
        mutable VecX x, b, r, d;
        mutable VecX saved_x, saved_b;        ///< the first correction and right side (W-cycle)
    };

    void build_fine_pattern(const PartitionedMatrix<Real>& A);
    void filter_fine_level(const std::vector<char>& kept);
    void set_fine_values(const PartitionedMatrix<Real>& A);
    void build_tentative(int l, const MatX3* positions);
    void build_coarse_patterns(int l);
    void coarsen_values(int l, const Parallelism& par, bool estimate_rho);
    void finish_setup(const Parallelism& par);
    void set_smoother(int l, const Parallelism& par);
    void vcycle(const Team& team, int l) const;
    void chebyshev(const Team& team, const Level& L, bool zero_initial) const;

    std::vector<Index> m_fine_source;         ///< level 0 slot -> block of A (-1: identity diagonal)
    std::vector<char> m_fine_transposed;
    std::vector<Index> m_lumped_begin, m_lumped_source;  ///< per fine row: blocks of A lumped onto A^F's diagonal
    AmgSettings m_settings;
    std::shared_ptr<const PartitionedPattern> m_pattern;
    Index m_num_parts = 0;
    std::vector<char> m_free;
    std::vector<Level> m_levels;
    Eigen::LLT<Eigen::MatrixXd> m_coarse_solver;
};

extern template class AmgPreconditioner<float>;
extern template class AmgPreconditioner<double>;

}  // namespace muslin
