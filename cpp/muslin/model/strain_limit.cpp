#include "muslin/model/strain_limit.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <limits>
#include <queue>
#include <tuple>

#include "muslin/model/scene_model.hpp"

namespace muslin {

namespace {
// Successive over-relaxation of the edge projection: the hanging jersey sheet of
// tests/model/test_strain_limit.py needed up to 620 passes per step to reach a 5% limit at 1.0,
// 287 at 1.5 and 120 at 1.8 (mean 248, 107, 44).
constexpr double kOverRelaxation = 1.8;
// The first passes project exactly (no over-relaxation): an over-relaxed edge ends shorter than its
// limit, and where the membrane's equilibrium needs more stretch than the limit allows (a cotton sheet
// pinned at two corners: 5.4% at the pins against a 3% limit) the solve stretches it back every step,
// a limit cycle that kept the sheet moving at 2 cm/s for ever.  Exact first passes leave such edges
// at the limit, so the sheet comes to rest; long chains of violations (hanging jersey) still get the
// over-relaxed passes after these.
constexpr int kExactPasses = 2;

/// Rest length of edge (a, b), scaled by the mean of its ends' rest-length scales (shrink/extend).
double scaled_rest_length(const SceneModel& model, Index a, Index b) {
    const VecX& scale = model.rest_length_scale();
    return 0.5 * (scale[a] + scale[b]) * (model.rest().row(b) - model.rest().row(a)).norm();
}

/// The limit an element with its material's own limit `own` gets (negative own: none of its own).
inline double effective_limit(double own, double fallback, bool override_materials) {
    return (override_materials || own < 0.0) ? fallback : own;
}
}  // namespace

StrainLimiter::StrainLimiter(const SceneModel& model) {
    const auto& edges = model.topology().edges();
    const Index n = model.num_vertices();
    m_inverse_mass.assign(n, 0.0);
    m_vertex_own_limit.resize(n);
    for (Index i = 0; i < n; ++i) {
        if (model.free_mask()[i] && model.vertex_mass()[i] > 0.0) m_inverse_mass[i] = 1.0 / model.vertex_mass()[i];
        m_vertex_own_limit[i] = model.materials()[model.cloth_of_vertex(i)].strain_limit;
    }
    // Greedy edge colouring in edge order (deterministic): no two edges of a colour share a vertex,
    // so the edges of one colour are projected in parallel without write conflicts.
    std::vector<std::vector<int>> colours_at(n);
    std::vector<int> colour(edges.size());
    int num_colours = 0;
    for (size_t e = 0; e < edges.size(); ++e) {
        const auto& at_a = colours_at[edges[e][0]];
        const auto& at_b = colours_at[edges[e][1]];
        int c = 0;
        while (std::find(at_a.begin(), at_a.end(), c) != at_a.end() || std::find(at_b.begin(), at_b.end(), c) != at_b.end())
            ++c;
        colour[e] = c;
        num_colours = std::max(num_colours, c + 1);
        colours_at[edges[e][0]].push_back(c);
        colours_at[edges[e][1]].push_back(c);
    }
    compute_attachments(model, edges);
    // An open seam's vertices (issue 15) and their triangles and edges are not limited until the
    // seam welds: closing a seam stretches and shears the panel next to it, and the limit's
    // projection undid the seam springs' pull each step (a cotton skirt's side seam stalled 8 mm open).
    std::vector<char> on_open_seam(n, 0);
    for (const auto& pair : model.seams().pairs()) on_open_seam[pair[0]] = on_open_seam[pair[1]] = 1;
    for (Index i = 0; i < n; ++i)
        if (on_open_seam[i]) m_attachment[i] = -1;
    m_colour_begin.assign(num_colours + 1, 0);
    for (int c : colour) ++m_colour_begin[c + 1];
    for (int c = 0; c < num_colours; ++c) m_colour_begin[c + 1] += m_colour_begin[c];
    std::vector<Index> fill(m_colour_begin.begin(), m_colour_begin.end() - 1);
    m_edges.resize(edges.size());
    m_rest_length.resize(edges.size());
    m_edge_own_limit.resize(edges.size());
    for (size_t e = 0; e < edges.size(); ++e) {
        const Index slot = fill[colour[e]]++;
        m_edges[slot] = edges[e];
        m_rest_length[slot] = scaled_rest_length(model, edges[e][0], edges[e][1]);
        m_edge_own_limit[slot] = m_vertex_own_limit[edges[e][0]];  // an edge lies within one cloth
    }
    // Yarn constraints of orthotropic triangles, greedily coloured like the edges; their cloths'
    // edges are not limited.
    const MembraneEnergy& membrane = model.membrane();
    const MatX3i& T = model.topology().triangles();
    std::vector<char> orthotropic_vertex(n, 0);
    std::vector<Fibre> fibres;
    std::vector<int> fibre_colour;
    std::vector<std::vector<int>> fibre_colours_at(n);
    int num_fibre_colours = 0;
    for (Index f = 0; f < T.rows(); ++f) {
        if (!membrane.is_orthotropic(f)) continue;
        for (int a = 0; a < 3; ++a) orthotropic_vertex[T(f, a)] = 1;
        if (on_open_seam[T(f, 0)] || on_open_seam[T(f, 1)] || on_open_seam[T(f, 2)]) continue;
        const Mat2& Dm_inv = membrane.rest_inverse()[f];
        Fibre fibre;
        for (int a = 0; a < 3; ++a) fibre.v[a] = T(f, a);
        for (int k = 0; k < 2; ++k) {
            fibre.c[k][1] = Dm_inv(0, k);
            fibre.c[k][2] = Dm_inv(1, k);
            fibre.c[k][0] = -(Dm_inv(0, k) + Dm_inv(1, k));
        }
        fibre.own_limit = m_vertex_own_limit[T(f, 0)];
        int c = 0;
        auto used = [&](int colour) {
            for (int a = 0; a < 3; ++a) {
                const auto& at = fibre_colours_at[T(f, a)];
                if (std::find(at.begin(), at.end(), colour) != at.end()) return true;
            }
            return false;
        };
        while (used(c)) ++c;
        for (int a = 0; a < 3; ++a) fibre_colours_at[T(f, a)].push_back(c);
        num_fibre_colours = std::max(num_fibre_colours, c + 1);
        fibres.push_back(fibre);
        fibre_colour.push_back(c);
    }
    m_fibre_colour_begin.assign(num_fibre_colours + 1, 0);
    for (int c : fibre_colour) ++m_fibre_colour_begin[c + 1];
    for (int c = 0; c < num_fibre_colours; ++c) m_fibre_colour_begin[c + 1] += m_fibre_colour_begin[c];
    std::vector<Index> fibre_fill(m_fibre_colour_begin.begin(), m_fibre_colour_begin.end() - 1);
    m_fibres.resize(fibres.size());
    for (size_t k = 0; k < fibres.size(); ++k) m_fibres[fibre_fill[fibre_colour[k]]++] = fibres[k];
    m_edge_limited.resize(m_edges.size());
    for (size_t k = 0; k < m_edges.size(); ++k)
        m_edge_limited[k] = orthotropic_vertex[m_edges[k][0]] || on_open_seam[m_edges[k][0]] || on_open_seam[m_edges[k][1]]
                                ? 0 : 1;
}

bool StrainLimiter::active(double fallback_limit, bool override_materials) const {
    for (double own : m_vertex_own_limit)
        if (effective_limit(own, fallback_limit, override_materials) > 0.0) return true;
    return false;
}

void StrainLimiter::compute_attachments(const SceneModel& model, const std::vector<std::array<Index, 2>>& edges) {
    // Multi-source Dijkstra from every pinned vertex over the rest edges; ties go to the smaller pin
    // index, so the result depends on the mesh alone.
    const Index n = model.num_vertices();
    std::vector<Index> begin(n + 1, 0), neighbour(2 * edges.size());
    for (const auto& e : edges) ++begin[e[0] + 1], ++begin[e[1] + 1];
    for (Index i = 0; i < n; ++i) begin[i + 1] += begin[i];
    std::vector<Index> fill(begin.begin(), begin.end() - 1);
    for (const auto& e : edges) neighbour[fill[e[0]]++] = e[1], neighbour[fill[e[1]]++] = e[0];
    m_attachment.assign(n, -1);
    m_attachment_distance.assign(n, std::numeric_limits<double>::infinity());
    using Item = std::tuple<double, Index, Index>;  // distance, pin, vertex
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
    for (Index i = 0; i < n; ++i)
        if (!model.free_mask()[i]) queue.emplace(0.0, i, i);
    std::vector<char> done(n, 0);
    while (!queue.empty()) {
        const auto [d, pin, i] = queue.top();
        queue.pop();
        if (done[i]) continue;
        done[i] = 1;
        m_attachment[i] = pin;
        m_attachment_distance[i] = d;
        for (Index k = begin[i]; k < begin[i + 1]; ++k) {
            const Index j = neighbour[k];
            if (!done[j]) queue.emplace(d + scaled_rest_length(model, i, j), pin, j);
        }
    }
    for (Index i = 0; i < n; ++i)
        if (!model.free_mask()[i]) m_attachment[i] = -1;  // pins hold themselves
}

StrainLimitStats StrainLimiter::apply(const MatX3& x0, MatX3& x1, MatX3& v1, double h, double fallback_limit,
                                      bool override_materials, int max_iterations, const Parallelism& par,
                                      double tolerance) const {
    StrainLimitStats stats;
    const Index n = static_cast<Index>(m_inverse_mass.size());
    std::vector<char> moved(n, 0);
    // Long-range attachments: pinned vertices do not move, so every vertex is projected at once.
    std::atomic<Index> tethered{0};
    parallel_for(n, par, [&](Index begin, Index end) {
        Index count = 0;
        for (Index i = begin; i < end; ++i) {
            const Index pin = m_attachment[i];
            if (pin < 0 || m_inverse_mass[i] == 0.0) continue;
            const double limit = effective_limit(m_vertex_own_limit[i], fallback_limit, override_materials);
            if (!(limit > 0.0)) continue;
            const Vec3 d = (x1.row(i) - x1.row(pin)).transpose();
            const double length = d.norm(), allowed = (1.0 + limit) * m_attachment_distance[i];
            if (!(length > allowed * (1.0 + tolerance))) continue;
            x1.row(i) = x1.row(pin) + (allowed / length) * d.transpose();
            moved[i] = 1;
            ++count;
        }
        tethered += count;
    });
    stats.tethered_vertices = tethered;
    // The first pass's largest excess: each chunk keeps its own and notes it once, a maximum that
    // comes out the same whatever order the threads come in.
    std::atomic<double> worst_excess{0.0};
    auto note_excess = [&](double excess) {
        double seen = worst_excess.load(std::memory_order_relaxed);
        while (excess > seen && !worst_excess.compare_exchange_weak(seen, excess, std::memory_order_relaxed)) {
        }
    };
    for (int pass = 0; pass < max_iterations; ++pass) {
        // One Gauss-Seidel pass colour by colour; each edge too long is projected back to
        // (1 + limit) rest lengths at once.  Counts and maxima are order-independent reductions.
        std::atomic<Index> violated{0};
        for (size_t c = 0; c + 1 < m_colour_begin.size(); ++c) {
            const Index first = m_colour_begin[c];
            parallel_for(m_colour_begin[c + 1] - first, par, [&](Index begin, Index end) {
                Index count = 0;
                double worst = 0.0;
                for (Index k = first + begin; k < first + end; ++k) {
                    const auto [a, b] = m_edges[k];
                    const double wa = m_inverse_mass[a], wb = m_inverse_mass[b];
                    if (wa + wb == 0.0 || !m_edge_limited[k]) continue;
                    const double limit = effective_limit(m_edge_own_limit[k], fallback_limit, override_materials);
                    if (!(limit > 0.0)) continue;
                    const Vec3 d = (x1.row(b) - x1.row(a)).transpose();
                    const double length = d.norm(), allowed = (1.0 + limit) * m_rest_length[k];
                    if (!(length > allowed * (1.0 + tolerance))) continue;
                    ++count;
                    worst = std::max(worst, length / allowed - 1.0);
                    const double omega = pass < kExactPasses ? 1.0 : kOverRelaxation;
                    const Vec3 shorten = (omega * (length - allowed) / (length * (wa + wb))) * d;
                    x1.row(a) += wa * shorten.transpose();
                    x1.row(b) -= wb * shorten.transpose();
                    moved[a] = moved[b] = 1;  // no other edge of this colour touches a or b
                }
                violated += count;
                if (pass == 0) note_excess(worst);
            }, 512);
        }
        // Yarn constraints, colour by colour: C = |F e_k| - (1 + limit) <= 0 with F e_k = sum_a c_a x_a,
        // projected along its gradient c_a n (n = F e_k / |F e_k|), weighted by inverse masses.
        for (size_t c = 0; c + 1 < m_fibre_colour_begin.size(); ++c) {
            const Index first = m_fibre_colour_begin[c];
            parallel_for(m_fibre_colour_begin[c + 1] - first, par, [&](Index begin, Index end) {
                Index count = 0;
                double worst = 0.0;
                for (Index k = first + begin; k < first + end; ++k) {
                    const Fibre& fibre = m_fibres[k];
                    const double limit = effective_limit(fibre.own_limit, fallback_limit, override_materials);
                    if (!(limit > 0.0)) continue;
                    for (int axis = 0; axis < 2; ++axis) {
                        Vec3 stretch = Vec3::Zero();
                        double denominator = 0.0;
                        for (int a = 0; a < 3; ++a) {
                            stretch += fibre.c[axis][a] * x1.row(fibre.v[a]).transpose();
                            denominator += m_inverse_mass[fibre.v[a]] * fibre.c[axis][a] * fibre.c[axis][a];
                        }
                        const double length = stretch.norm(), allowed = 1.0 + limit;
                        if (denominator == 0.0 || !(length > allowed * (1.0 + tolerance))) continue;
                        ++count;
                        worst = std::max(worst, length / allowed - 1.0);
                        const double omega = pass < kExactPasses ? 1.0 : kOverRelaxation;
                        const Vec3 step = (omega * (length - allowed) / (length * denominator)) * stretch;
                        for (int a = 0; a < 3; ++a) {
                            const Index i = fibre.v[a];
                            if (m_inverse_mass[i] == 0.0) continue;
                            x1.row(i) -= (m_inverse_mass[i] * fibre.c[axis][a]) * step.transpose();
                            moved[i] = 1;  // no other triangle of this colour touches i
                        }
                    }
                }
                violated += count;
                if (pass == 0) note_excess(worst);
            }, 512);
        }
        if (pass == 0) {
            stats.limited_edges = violated;
            stats.worst_excess = worst_excess;
        }
        if (violated == 0) break;
        ++stats.iterations;
    }
    // Velocities follow the limited positions (x1 = x0 + h v1) where the limit moved a vertex; with
    // nothing beyond the limit, x1 and v1 are untouched.
    if (stats.iterations > 0 || stats.tethered_vertices > 0)
        parallel_for(n, par, [&](Index begin, Index end) {
            for (Index i = begin; i < end; ++i)
                if (moved[i]) v1.row(i) = (x1.row(i) - x0.row(i)) / h;
        });
    return stats;
}

double StrainLimiter::max_strain(const MatX3& x) const {
    double largest = 0.0;
    for (size_t k = 0; k < m_edges.size(); ++k)
        if (m_edge_limited[k])
            largest = std::max(largest, (x.row(m_edges[k][1]) - x.row(m_edges[k][0])).norm() / m_rest_length[k] - 1.0);
    for (const Fibre& fibre : m_fibres)
        for (int axis = 0; axis < 2; ++axis) {
            Vec3 stretch = Vec3::Zero();
            for (int a = 0; a < 3; ++a) stretch += fibre.c[axis][a] * x.row(fibre.v[a]).transpose();
            largest = std::max(largest, stretch.norm() - 1.0);
        }
    return largest;
}

}  // namespace muslin
