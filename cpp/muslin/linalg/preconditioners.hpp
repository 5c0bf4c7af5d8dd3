#pragma once
#include <memory>
#include <string>
#include <vector>

#include "muslin/linalg/partitioned_matrix.hpp"

namespace muslin {

enum class PreconditionerKind {
    block_jacobi,     ///< z_i = A_ii^-1 r_i
    partitioned_ssor, ///< block SSOR on each part's Aloc, Aext dropped (paper sec. 4.3): parallel
    global_ssor,      ///< block SSOR on the whole matrix: serial, for comparison
};

PreconditionerKind preconditioner_from_name(const std::string& name);
std::string preconditioner_name(PreconditionerKind kind);

/// Preconditioner over a PartitionedMatrix.  setup() runs per part (parallel); apply_part()
/// computes z = M^-1 r on one part's rows when the preconditioner is part-local, otherwise
/// apply_all() runs once on one thread.
template <typename Real>
class Preconditioner {
public:
    virtual ~Preconditioner() = default;
    /// Inverts the 3x3 diagonal blocks of part p (all kinds need them).
    void setup_part(const PartitionedMatrix<Real>& A, Index p);
    virtual bool part_local() const { return true; }
    virtual void apply_part(const PartitionedMatrix<Real>& A, Index p, const VecX& r, VecX& z) const = 0;
    virtual void apply_all(const PartitionedMatrix<Real>& A, const VecX& r, VecX& z) const;

    static std::unique_ptr<Preconditioner> make(PreconditionerKind kind, double omega);

protected:
    std::vector<Mat3> m_inverse_diagonal;
};

template <typename Real>
class BlockJacobiPreconditioner final : public Preconditioner<Real> {
public:
    void apply_part(const PartitionedMatrix<Real>& A, Index p, const VecX& r, VecX& z) const override;
};

/// Symmetric block SSOR, M = (D + wL) D^-1 (D + wU) / (w (2 - w)): a forward sweep
/// (D + wL) u = w (2 - w) r, then a backward sweep (D + wU) z = D u.  On Aloc alone per part
/// (partitioned) or over every block including Aext (global).
template <typename Real>
class SsorPreconditioner final : public Preconditioner<Real> {
public:
    SsorPreconditioner(double omega, bool global) : m_omega(omega), m_global(global) {}
    bool part_local() const override { return !m_global; }
    void apply_part(const PartitionedMatrix<Real>& A, Index p, const VecX& r, VecX& z) const override;
    void apply_all(const PartitionedMatrix<Real>& A, const VecX& r, VecX& z) const override;

private:
    void sweep(const PartitionedMatrix<Real>& A, Index row_begin, Index row_end, bool use_ext, const VecX& r,
               VecX& z) const;
    double m_omega;
    bool m_global;
};

}  // namespace muslin
