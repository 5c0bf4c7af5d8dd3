#include "muslin/linalg/pcg.hpp"

#include <chrono>
#include <cmath>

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

double sum_in_part_order(const std::vector<double>& partial) {
    double s = 0.0;
    for (double v : partial) s += v;
    return s;
}

}  // namespace

template <typename Real>
void setup_preconditioner(Preconditioner<Real>& M, const PartitionedMatrix<Real>& A, const Parallelism& par) {
    parallel_for(
        A.pattern().num_parts(), par,
        [&](Index p0, Index p1) {
            for (Index p = p0; p < p1; ++p) M.setup_part(A, p);
        },
        1);
}

template <typename Real>
PcgResult pcg(const PartitionedMatrix<Real>& A, const Preconditioner<Real>& M, const VecX& b, VecX& x,
              const std::vector<char>& free_mask, const PcgSettings& settings, const Parallelism& par,
              PcgTimers& timers) {
    const DomainDecomposition& dd = A.pattern().decomposition();
    const Index num_parts = dd.num_parts();
    const Index n = static_cast<Index>(b.size());
    VecX r(n), z(n), p(n), q(n);
    // One array per reduced quantity: a thread may start writing the next quantity while another
    // is still summing the previous one, so arrays are never shared between two reductions that
    // are not separated by a barrier (sharing one was a race that could split the team's decisions).
    std::vector<double> partial_bb(num_parts), partial_rr(num_parts), partial_rz(num_parts), partial_pq(num_parts);
    PcgResult result;
    const double tol2 = settings.tolerance * settings.tolerance;

    run_team(par, num_parts, [&](const Team& team) {
        const auto [part_first, part_last] = team.share(num_parts);
        PhaseClock clock(team.thread() == 0);
        auto for_rows = [&](auto&& body) {
            for (Index part = part_first; part < part_last; ++part) body(part, dd.part_begin(part), dd.part_end(part));
        };
        auto filter_rows = [&](VecX& v, Index begin, Index end) {
            for (Index i = begin; i < end; ++i)
                if (!free_mask[i]) v.segment<3>(3 * i).setZero();
        };
        auto apply_preconditioner = [&]() {
            if (M.part_local()) {
                for_rows([&](Index part, Index, Index) { M.apply_part(A, part, r, z); });
            } else {  // global SSOR: one thread sweeps everything (r must be complete first)
                team.barrier();
                if (team.thread() == 0) M.apply_all(A, r, z);
                team.barrier();
            }
        };

        // r = S (b - A x), ||S b||
        for_rows([&](Index part, Index, Index) { A.multiply_part(part, x, q); });
        clock.lap(timers.spmv);
        for_rows([&](Index part, Index begin, Index end) {
            double bb = 0.0, rr = 0.0;
            for (Index i = begin; i < end; ++i) {
                if (!free_mask[i]) {
                    r.segment<3>(3 * i).setZero();
                    continue;
                }
                const Vec3 bi = b.segment<3>(3 * i);
                r.segment<3>(3 * i) = bi - q.segment<3>(3 * i);
                bb += bi.squaredNorm();
                rr += r.segment<3>(3 * i).squaredNorm();
            }
            partial_bb[part] = bb;
            partial_rr[part] = rr;
        });
        team.barrier();
        const double bb = sum_in_part_order(partial_bb);
        double rr = sum_in_part_order(partial_rr);
        const double b_norm2 = bb > 0.0 ? bb : 1.0;
        clock.lap(timers.vector_ops);
        if (rr <= tol2 * b_norm2) {
            if (team.thread() == 0) result = {0, std::sqrt(rr / b_norm2), true};
            return;
        }
        apply_preconditioner();
        clock.lap(timers.pc_apply);
        for_rows([&](Index part, Index begin, Index end) {
            filter_rows(z, begin, end);
            double rz = 0.0;
            for (Index i = begin; i < end; ++i) {
                p.segment<3>(3 * i) = z.segment<3>(3 * i);
                rz += r.segment<3>(3 * i).dot(z.segment<3>(3 * i));
            }
            partial_rz[part] = rz;
        });
        team.barrier();
        double rz = sum_in_part_order(partial_rz);
        clock.lap(timers.vector_ops);

        int k = 0;
        bool converged = false;
        while (k < settings.max_iterations) {
            ++k;
            // q = S A p, p.q
            for_rows([&](Index part, Index begin, Index end) {
                A.multiply_part(part, p, q);
                filter_rows(q, begin, end);
                double pq = 0.0;
                for (Index i = begin; i < end; ++i) pq += p.segment<3>(3 * i).dot(q.segment<3>(3 * i));
                partial_pq[part] = pq;
            });
            team.barrier();
            const double pq = sum_in_part_order(partial_pq);
            clock.lap(timers.spmv);
            if (!(pq > 0.0)) break;  // not SPD on the free subspace, or breakdown: report as status
            const double alpha = rz / pq;
            for_rows([&](Index part, Index begin, Index end) {
                double rr_part = 0.0;
                for (Index i = begin; i < end; ++i) {
                    x.segment<3>(3 * i) += alpha * p.segment<3>(3 * i);
                    r.segment<3>(3 * i) -= alpha * q.segment<3>(3 * i);
                    rr_part += r.segment<3>(3 * i).squaredNorm();
                }
                partial_rr[part] = rr_part;
            });
            clock.lap(timers.vector_ops);
            apply_preconditioner();
            clock.lap(timers.pc_apply);
            for_rows([&](Index part, Index begin, Index end) {
                filter_rows(z, begin, end);
                double rz_part = 0.0;
                for (Index i = begin; i < end; ++i) rz_part += r.segment<3>(3 * i).dot(z.segment<3>(3 * i));
                partial_rz[part] = rz_part;
            });
            team.barrier();
            rr = sum_in_part_order(partial_rr);
            const double rz_new = sum_in_part_order(partial_rz);
            if (rr <= tol2 * b_norm2) {
                converged = true;
                clock.lap(timers.vector_ops);
                break;
            }
            const double beta = rz_new / rz;
            rz = rz_new;
            for_rows([&](Index, Index begin, Index end) {
                for (Index i = begin; i < end; ++i) p.segment<3>(3 * i) = z.segment<3>(3 * i) + beta * p.segment<3>(3 * i);
            });
            team.barrier();  // the next SpMV reads p on neighbouring parts
            clock.lap(timers.vector_ops);
        }
        if (team.thread() == 0) result = {k, std::sqrt(rr / b_norm2), converged};
    });
    return result;
}

template void setup_preconditioner<float>(Preconditioner<float>&, const PartitionedMatrix<float>&, const Parallelism&);
template void setup_preconditioner<double>(Preconditioner<double>&, const PartitionedMatrix<double>&, const Parallelism&);
template PcgResult pcg<float>(const PartitionedMatrix<float>&, const Preconditioner<float>&, const VecX&, VecX&,
                              const std::vector<char>&, const PcgSettings&, const Parallelism&, PcgTimers&);
template PcgResult pcg<double>(const PartitionedMatrix<double>&, const Preconditioner<double>&, const VecX&, VecX&,
                               const std::vector<char>&, const PcgSettings&, const Parallelism&, PcgTimers&);

}  // namespace muslin
