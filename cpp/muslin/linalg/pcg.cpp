#include "muslin/linalg/pcg.hpp"

#include <chrono>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace muslin {

namespace {

using Clock = std::chrono::steady_clock;

/// Thread 0's stopwatch: charges the time since the last lap to one phase.
class PhaseClock {
public:
    explicit PhaseClock(bool active) : m_active(active), m_last(Clock::now()) {}
    void lap(double& phase) {
        if (!m_active) return;
        const auto now = Clock::now();
        phase += std::chrono::duration<double>(now - m_last).count();
        m_last = now;
    }

private:
    bool m_active;
    Clock::time_point m_last;
};

/// The convergence rule both PCGs share: CG stops on the preconditioned norm, but only the true
/// relative residual (squared: relative2) decides "converged".  When they disagree, CG restarts
/// from the true residual with the M-norm target `stop` tightened by the miss; returns false to
/// restart, true to end (converged or out of budget).
bool finish_or_tighten(double relative2, double tol2, bool breakdown, bool out_of_iterations, int attempt,
                       double& stop, bool& converged) {
    constexpr int kMaxRestarts = 8;
    if (relative2 <= tol2) {
        converged = true;
        return true;
    }
    if (breakdown || out_of_iterations || attempt >= kMaxRestarts) return true;
    stop *= std::max(1e-8, 0.25 * tol2 / relative2);
    return false;
}

double sum_in_part_order(const std::vector<double>& partial) {
    double s = 0.0;
    for (double v : partial) s += v;
    return s;
}

}  // namespace

template <typename Real>
void setup_preconditioner(SsorSplitting<Real>& M, const PartitionedMatrix<Real>& A, const Parallelism& par) {
    M.prepare(A);
    parallel_for(
        A.pattern().num_parts(), par,
        [&](Index p0, Index p1) {
            for (Index p = p0; p < p1; ++p) M.setup_part(A, p);
        },
        1);    M.throw_if_not_spd();
}

template <typename Real>
void apply_ssor_inverse(const SsorSplitting<Real>& M, const PartitionedMatrix<Real>& A, const VecX& r, VecX& z,
                        const std::vector<char>& free_mask, const Parallelism& par) {
    const DomainDecomposition& dd = A.pattern().decomposition();
    VecX w(r.size()), v(r.size());
    z.resize(r.size());
    auto rows = [&](Index begin, Index end) {
        M.forward_solve(A, begin, end, r, w, free_mask);
        M.scale_by_dtilde(A, begin, end, w, v);
        M.backward_solve(A, begin, end, v, z, free_mask);
    };
    if (!M.part_local()) return rows(0, A.num_rows());
    parallel_for(
        dd.num_parts(), par,
        [&](Index p0, Index p1) {
            for (Index p = p0; p < p1; ++p) rows(dd.part_begin(p), dd.part_end(p));
        },
        1);
}

template <typename Real>
PcgResult pcg(const PartitionedMatrix<Real>& A, const SsorSplitting<Real>& M, const VecX& b, VecX& x,
              const std::vector<char>& free_mask, const PcgSettings& settings, const Parallelism& par,
              PcgTimers& timers, const StencilCouplings* couplings) {
    const DomainDecomposition& dd = A.pattern().decomposition();
    const Index num_parts = dd.num_parts();
    const Index n = static_cast<Index>(b.size());
    // r: true residual; rh, z, p: residual, preconditioned residual and direction of the split
    // system; t = (D~ + U)^-1 p; w, v: work vectors.
    VecX r(n), rh(n), z(n), p(n), t(n), w(n), v(n), sb(n), bh(n);
    // One array per reduced quantity: a thread may start writing the next quantity while another
    // is still summing the previous one, so no array is reused by two reductions that are not
    // separated by a barrier (that race split the team's decisions and deadlocked it).
    std::vector<double> partial_bb(num_parts), partial_rr(num_parts), partial_rz(num_parts), partial_pq(num_parts),
        partial_b_m(num_parts);
    PcgResult result;
    const double tol2 = settings.tolerance * settings.tolerance;

    run_team(par, num_parts, [&](const Team& team) {
        const auto [part_first, part_last] = team.share(num_parts);
        PhaseClock clock(team.thread() == 0);
        auto for_parts = [&](auto&& body) {
            for (Index part = part_first; part < part_last; ++part) body(part, dd.part_begin(part), dd.part_end(part));
        };
        // Triangular solves: per part, or (global SSOR) all rows on thread 0 between barriers.
        auto solve = [&](bool backward, const VecX& in, VecX& out) {
            if (M.part_local()) {
                for_parts([&](Index, Index begin, Index end) {
                    if (backward) M.backward_solve(A, begin, end, in, out, free_mask);
                    else M.forward_solve(A, begin, end, in, out, free_mask);
                });
                return;
            }
            team.barrier();
            if (team.thread() == 0) {
                if (backward) M.backward_solve(A, 0, A.num_rows(), in, out, free_mask);
                else M.forward_solve(A, 0, A.num_rows(), in, out, free_mask);
            }
            team.barrier();
        };
        auto true_residual = [&](double& rr_out) {  // r = S (b - A x); needs x complete
            if (couplings) couplings->project(team, x);
            for_parts([&](Index part, Index begin, Index end) {
                A.multiply_part(part, x, w);
                if (couplings) couplings->multiply_add_rows(begin, end, x, w);
                double rr = 0.0;
                for (Index i = begin; i < end; ++i) {
                    if (!free_mask[i]) {
                        r.segment<3>(3 * i).setZero();
                        continue;
                    }
                    r.segment<3>(3 * i) = b.segment<3>(3 * i) - w.segment<3>(3 * i);
                    rr += r.segment<3>(3 * i).squaredNorm();
                }
                partial_rr[part] = rr;
            });
            team.barrier();
            rr_out = sum_in_part_order(partial_rr);
        };

        double rr = 0.0;
        for_parts([&](Index part, Index begin, Index end) {
            double bb = 0.0;
            for (Index i = begin; i < end; ++i) {
                if (free_mask[i]) sb.segment<3>(3 * i) = b.segment<3>(3 * i);
                else sb.segment<3>(3 * i).setZero();
                bb += sb.segment<3>(3 * i).squaredNorm();
            }
            partial_bb[part] = bb;
        });
        true_residual(rr);
        const double bb = sum_in_part_order(partial_bb);
        const double b_norm2 = bb > 0.0 ? bb : 1.0;
        clock.lap(timers.spmv);

        // The stopping scale: the M-norm of S b, (S b)^T M^-1 (S b), from bh = (D~ + L)^-1 S b.
        solve(false, sb, bh);
        clock.lap(timers.pc_apply);
        for_parts([&](Index part, Index begin, Index end) {
            M.scale_by_dtilde(A, begin, end, bh, w);
            double bmb = 0.0;
            for (Index i = begin; i < end; ++i) bmb += bh.segment<3>(3 * i).dot(w.segment<3>(3 * i));
            partial_b_m[part] = bmb;
        });
        team.barrier();
        const double b_m = sum_in_part_order(partial_b_m);
        double stop = tol2 * (b_m > 0.0 ? b_m : 1.0);
        clock.lap(timers.vector_ops);

        int k = 0;
        bool converged = false;
        // CG stops on the preconditioned norm (Baraff & Witkin's criterion), but only the true
        // residual decides "converged": when the two disagree (an ill-conditioned preconditioner),
        // CG restarts from the true residual with the M-norm target tightened by the miss.
        for (int attempt = 0;; ++attempt) {
            // rh = (D~ + L)^-1 r, z = D~ rh, p = z.
            solve(false, r, rh);
            clock.lap(timers.pc_apply);
            for_parts([&](Index part, Index begin, Index end) {
                M.scale_by_dtilde(A, begin, end, rh, z);
                double rz_part = 0.0;
                for (Index i = begin; i < end; ++i) {
                    p.segment<3>(3 * i) = z.segment<3>(3 * i);
                    rz_part += rh.segment<3>(3 * i).dot(z.segment<3>(3 * i));
                }
                partial_rz[part] = rz_part;
            });
            team.barrier();
            double rz = sum_in_part_order(partial_rz);
            clock.lap(timers.vector_ops);

            bool breakdown = false;
            while (rz > stop && k < settings.max_iterations) {
                ++k;
                // q = A^ p = t + (D~ + L)^-1 (p + (D - 2 D~) t + E t + C t),  t = (D~ + U)^-1 p
                solve(true, p, t);
                team.barrier();  // the explicit product reads t on neighbouring parts
                clock.lap(timers.pc_apply);
                if (couplings) couplings->project(team, t);
                for_parts([&](Index part, Index begin, Index end) {
                    M.add_explicit_part(A, part, p, t, w);
                    if (couplings) couplings->multiply_add_rows(begin, end, t, w);  // + C t, outside A's split
                });
                clock.lap(timers.spmv);
                solve(false, w, v);
                clock.lap(timers.pc_apply);
                for_parts([&](Index part, Index begin, Index end) {
                    double pq = 0.0;
                    for (Index i = begin; i < end; ++i) {
                        v.segment<3>(3 * i) += t.segment<3>(3 * i);  // v <- q
                        pq += p.segment<3>(3 * i).dot(v.segment<3>(3 * i));
                    }
                    partial_pq[part] = pq;
                });
                team.barrier();
                const double pq = sum_in_part_order(partial_pq);
                if (!(pq > 0.0)) {  // not SPD on the free subspace, or breakdown: report as status
                    breakdown = true;
                    break;
                }
                const double alpha = rz / pq;
                for_parts([&](Index part, Index begin, Index end) {
                    for (Index i = begin; i < end; ++i) {
                        x.segment<3>(3 * i) += alpha * t.segment<3>(3 * i);  // x = (D~ + U)^-1 x^
                        rh.segment<3>(3 * i) -= alpha * v.segment<3>(3 * i);
                    }
                    M.scale_by_dtilde(A, begin, end, rh, z);
                    double rz_part = 0.0;
                    for (Index i = begin; i < end; ++i) rz_part += rh.segment<3>(3 * i).dot(z.segment<3>(3 * i));
                    partial_rz[part] = rz_part;
                });
                team.barrier();
                const double rz_new = sum_in_part_order(partial_rz);
                if (rz_new <= stop) {
                    rz = rz_new;
                    clock.lap(timers.vector_ops);
                    break;
                }
                const double beta = rz_new / rz;
                rz = rz_new;
                // p is read next by this part's own backward solve only (global SSOR synchronises first).
                for_parts([&](Index, Index begin, Index end) {
                    for (Index i = begin; i < end; ++i) p.segment<3>(3 * i) = z.segment<3>(3 * i) + beta * p.segment<3>(3 * i);
                });
                clock.lap(timers.vector_ops);
            }
            team.barrier();  // x complete
            true_residual(rr);
            clock.lap(timers.spmv);
            if (finish_or_tighten(rr / b_norm2, tol2, breakdown, k >= settings.max_iterations, attempt, stop, converged))
                break;
        }
        if (team.thread() == 0) result = {k, std::sqrt(rr / b_norm2), converged};
    });
    return result;
}

template <typename Real>
PcgResult pcg_preconditioned(const PartitionedMatrix<Real>& A, const TeamPreconditioner& M, const VecX& b, VecX& x,
                             const std::vector<char>& free_mask, const PcgSettings& settings, const Parallelism& par,
                             PcgTimers& timers, const StencilCouplings* couplings) {
    const DomainDecomposition& dd = A.pattern().decomposition();
    const Index num_parts = dd.num_parts();
    if (M.num_parts() != num_parts) throw std::invalid_argument("pcg_preconditioned: preconditioner has other parts");
    const Index n = static_cast<Index>(b.size());
    VecX r(n), z(n), p(n), q(n);
    // One array per reduced quantity (see pcg()).
    std::vector<double> partial_bb(num_parts), partial_rr(num_parts), partial_rz(num_parts), partial_pq(num_parts),
        partial_rr_rec(num_parts);
    PcgResult result;
    const double tol2 = settings.tolerance * settings.tolerance;

    run_team(par, num_parts, [&](const Team& team) {
        const auto [part_first, part_last] = team.share(num_parts);
        PhaseClock clock(team.thread() == 0);
        auto for_parts = [&](auto&& body) {
            for (Index part = part_first; part < part_last; ++part) body(part, dd.part_begin(part), dd.part_end(part));
        };
        auto true_residual = [&]() {  // r = S (b - A x); needs x complete
            if (couplings) couplings->project(team, x);
            for_parts([&](Index part, Index begin, Index end) {
                A.multiply_part(part, x, q);
                if (couplings) couplings->multiply_add_rows(begin, end, x, q);
                double rr = 0.0;
                for (Index i = begin; i < end; ++i) {
                    if (!free_mask[i]) {
                        r.segment<3>(3 * i).setZero();
                        continue;
                    }
                    r.segment<3>(3 * i) = b.segment<3>(3 * i) - q.segment<3>(3 * i);
                    rr += r.segment<3>(3 * i).squaredNorm();
                }
                partial_rr[part] = rr;
            });
            team.barrier();
            return sum_in_part_order(partial_rr);
        };
        auto precondition = [&]() {  // z = M^-1 r, rz = r^T z
            M.apply(team, r, z);
            clock.lap(timers.pc_apply);
            for_parts([&](Index part, Index begin, Index end) {
                double rz = 0.0;
                for (Index i = begin; i < end; ++i) {
                    if (!free_mask[i]) z.segment<3>(3 * i).setZero();
                    rz += r.segment<3>(3 * i).dot(z.segment<3>(3 * i));
                }
                partial_rz[part] = rz;
            });
            team.barrier();
            return sum_in_part_order(partial_rz);
        };

        for_parts([&](Index part, Index begin, Index end) {
            double bb = 0.0;
            for (Index i = begin; i < end; ++i)
                if (free_mask[i]) bb += b.segment<3>(3 * i).squaredNorm();
            partial_bb[part] = bb;
        });
        double rr = true_residual();
        const double bb = sum_in_part_order(partial_bb);
        const double b_norm2 = bb > 0.0 ? bb : 1.0;
        double stop = tol2 * b_norm2;
        clock.lap(timers.spmv);

        int k = 0;
        bool converged = false;
        for (int attempt = 0;; ++attempt) {
            bool breakdown = false;
            double rr_rec = rr;
            if (rr_rec > stop && k < settings.max_iterations) {
                double rz = precondition();
                for_parts([&](Index, Index begin, Index end) {
                    p.segment(3 * begin, 3 * (end - begin)) = z.segment(3 * begin, 3 * (end - begin));
                });
                team.barrier();  // the product reads p on neighbouring parts
                clock.lap(timers.vector_ops);
                while (k < settings.max_iterations) {
                    ++k;
                    // q = S A p (p is zero on constrained rows)
                    if (couplings) couplings->project(team, p);
                    for_parts([&](Index part, Index begin, Index end) {
                        A.multiply_part(part, p, q);
                        if (couplings) couplings->multiply_add_rows(begin, end, p, q);
                        double pq = 0.0;
                        for (Index i = begin; i < end; ++i) {
                            if (!free_mask[i]) q.segment<3>(3 * i).setZero();
                            pq += p.segment<3>(3 * i).dot(q.segment<3>(3 * i));
                        }
                        partial_pq[part] = pq;
                    });
                    team.barrier();
                    const double pq = sum_in_part_order(partial_pq);
                    clock.lap(timers.spmv);
                    if (!(pq > 0.0) || !(rz > 0.0)) {  // not SPD (matrix or preconditioner): a status
                        breakdown = true;
                        break;
                    }
                    const double alpha = rz / pq;
                    for_parts([&](Index part, Index begin, Index end) {
                        double s = 0.0;
                        for (Index i = begin; i < end; ++i) {
                            x.segment<3>(3 * i) += alpha * p.segment<3>(3 * i);
                            r.segment<3>(3 * i) -= alpha * q.segment<3>(3 * i);
                            s += r.segment<3>(3 * i).squaredNorm();
                        }
                        partial_rr_rec[part] = s;
                    });
                    team.barrier();
                    rr_rec = sum_in_part_order(partial_rr_rec);
                    clock.lap(timers.vector_ops);
                    if (rr_rec <= stop) break;
                    const double rz_new = precondition();
                    const double beta = rz_new / rz;
                    rz = rz_new;
                    for_parts([&](Index, Index begin, Index end) {
                        for (Index i = begin; i < end; ++i)
                            p.segment<3>(3 * i) = z.segment<3>(3 * i) + beta * p.segment<3>(3 * i);
                    });
                    team.barrier();
                    clock.lap(timers.vector_ops);
                }
            }
            team.barrier();  // x complete
            rr = true_residual();
            clock.lap(timers.spmv);
            if (finish_or_tighten(rr / b_norm2, tol2, breakdown, k >= settings.max_iterations, attempt, stop, converged))
                break;
        }
        if (team.thread() == 0) result = {k, std::sqrt(rr / b_norm2), converged};
    });
    return result;
}

template void setup_preconditioner<float>(SsorSplitting<float>&, const PartitionedMatrix<float>&, const Parallelism&);
template void setup_preconditioner<double>(SsorSplitting<double>&, const PartitionedMatrix<double>&, const Parallelism&);
template void apply_ssor_inverse<float>(const SsorSplitting<float>&, const PartitionedMatrix<float>&, const VecX&, VecX&,
                                        const std::vector<char>&, const Parallelism&);
template void apply_ssor_inverse<double>(const SsorSplitting<double>&, const PartitionedMatrix<double>&, const VecX&,
                                         VecX&, const std::vector<char>&, const Parallelism&);
template PcgResult pcg<float>(const PartitionedMatrix<float>&, const SsorSplitting<float>&, const VecX&, VecX&,
                              const std::vector<char>&, const PcgSettings&, const Parallelism&, PcgTimers&,
                              const StencilCouplings*);
template PcgResult pcg<double>(const PartitionedMatrix<double>&, const SsorSplitting<double>&, const VecX&, VecX&,
                               const std::vector<char>&, const PcgSettings&, const Parallelism&, PcgTimers&,
                              const StencilCouplings*);
template PcgResult pcg_preconditioned<float>(const PartitionedMatrix<float>&, const TeamPreconditioner&, const VecX&,
                                             VecX&, const std::vector<char>&, const PcgSettings&, const Parallelism&,
                                             PcgTimers&, const StencilCouplings*);
template PcgResult pcg_preconditioned<double>(const PartitionedMatrix<double>&, const TeamPreconditioner&, const VecX&,
                                              VecX&, const std::vector<char>&, const PcgSettings&, const Parallelism&,
                                              PcgTimers&, const StencilCouplings*);

}  // namespace muslin
