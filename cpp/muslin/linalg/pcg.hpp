#pragma once
#include <cmath>
#include <vector>

#include "muslin/common/timer.hpp"
#include "muslin/linalg/vector_ops.hpp"

namespace muslin {

struct PcgSettings {
    double tolerance = 1e-5;   ///< stop when ||r|| <= tolerance * ||S b||
    int max_iterations = 1000;
};

/// Outcome of a solve, returned as status (not thrown): the caller decides what to do.
struct PcgResult {
    int iterations = 0;
    double relative_residual = 0.0;
    bool converged = false;
};

/// Per-phase seconds accumulated by pcg() (names of the paper, sec. 6.2).
struct PcgTimers {
    double spmv = 0.0, pc_apply = 0.0, vector_ops = 0.0;
};

/// Preconditioned conjugate gradients with constraint filtering (Baraff & Witkin 1998, sec. 5.3):
/// solves A x = b on the free vertices while every constrained vertex (free_mask[i] == 0) keeps
/// the value x has on entry.  `x` is also the initial guess on the free vertices.
/// Matrix needs multiply(x, y, par); Preconditioner needs apply(r, z, par).
template <typename Matrix, typename Preconditioner>
PcgResult pcg(const Matrix& A, const Preconditioner& M, const VecX& b, VecX& x, const std::vector<char>& free_mask,
              const PcgSettings& settings, const Parallelism& par, PcgTimers& timers) {
    const Index n = static_cast<Index>(b.size());
    VecX r(n), z(n), p(n), q(n);
    PcgResult result;
    double b_norm = 0.0;
    {
        ScopedTimer t(timers.spmv);
        A.multiply(x, q, par);
    }
    double rz = 0.0;
    {
        ScopedTimer t(timers.vector_ops);
        r = b;
        filter(free_mask, r, par);
        b_norm = std::sqrt(dot(r, r, par));
        axpy(-1.0, q, r, par);
        filter(free_mask, r, par);
    }
    if (b_norm == 0.0) b_norm = 1.0;
    double r_norm = 0.0;
    {
        ScopedTimer t(timers.vector_ops);
        r_norm = std::sqrt(dot(r, r, par));
    }
    if (r_norm <= settings.tolerance * b_norm) {
        result.relative_residual = r_norm / b_norm;
        result.converged = true;
        return result;
    }
    {
        ScopedTimer t(timers.pc_apply);
        M.apply(r, z, par);
    }
    {
        ScopedTimer t(timers.vector_ops);
        filter(free_mask, z, par);
        p = z;
        rz = dot(r, z, par);
    }
    for (int k = 1; k <= settings.max_iterations; ++k) {
        {
            ScopedTimer t(timers.spmv);
            A.multiply(p, q, par);
        }
        {
            ScopedTimer t(timers.vector_ops);
            filter(free_mask, q, par);
            const double pq = dot(p, q, par);
            if (!(pq > 0.0)) {  // not SPD on the free subspace, or breakdown: report, do not throw
                result.iterations = k;
                result.relative_residual = r_norm / b_norm;
                return result;
            }
            const double alpha = rz / pq;
            axpy(alpha, p, x, par);
            axpy(-alpha, q, r, par);
            r_norm = std::sqrt(dot(r, r, par));
        }
        result.iterations = k;
        if (r_norm <= settings.tolerance * b_norm) {
            result.converged = true;
            break;
        }
        {
            ScopedTimer t(timers.pc_apply);
            M.apply(r, z, par);
        }
        {
            ScopedTimer t(timers.vector_ops);
            filter(free_mask, z, par);
            const double rz_new = dot(r, z, par);
            xpby(z, rz_new / rz, p, par);
            rz = rz_new;
        }
    }
    result.relative_residual = r_norm / b_norm;
    return result;
}

}  // namespace muslin
