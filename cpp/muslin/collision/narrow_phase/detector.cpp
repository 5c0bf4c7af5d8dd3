#include "muslin/collision/narrow_phase/detector.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

#include "muslin/collision/narrow_phase/ccd.hpp"
#include "muslin/collision/narrow_phase/ccd_filter.hpp"
#include "muslin/collision/narrow_phase/proximity.hpp"
#include "muslin/common/parallel.hpp"

namespace muslin {

namespace {

struct alignas(64) SlotOutput {
    ContactSet contacts;
    std::int64_t vt_tests = 0, ee_tests = 0, filtered = 0, skipped = 0, separated = 0;
};

inline Vec3 row(ConstRefX3 x, Index i) { return x.row(i).transpose(); }

/// Whether the boxes of two point sets lie farther apart than `gap` along some axis, so that no points
/// of their convex hulls are within `gap`: proximity's cheap rejection before the exact distance.
/// The factor keeps it conservative against the exact tests' own rounding.
template <size_t A, size_t B>
bool boxes_apart(const std::array<Vec3, A>& a, const std::array<Vec3, B>& b, double gap) {
    const double reach = gap * (1.0 + 1e-9);
    for (int axis = 0; axis < 3; ++axis) {
        double a_lo = a[0][axis], a_hi = a_lo, b_lo = b[0][axis], b_hi = b_lo;
        for (size_t k = 1; k < A; ++k) a_lo = std::min(a_lo, a[k][axis]), a_hi = std::max(a_hi, a[k][axis]);
        for (size_t k = 1; k < B; ++k) b_lo = std::min(b_lo, b[k][axis]), b_hi = std::max(b_hi, b[k][axis]);
        if (b_lo - a_hi > reach || a_lo - b_hi > reach) return true;
    }
    return false;
}

/// How far a proximity pair of edges (or of the triangles holding them) with vertices `a` and `b`
/// can matter (DetectionSettings::vertex_reach); thickness_m without a vertex_reach.
template <size_t A, size_t B>
double pair_reach(const DetectionSettings& s, const std::array<Index, A>& a, const std::array<Index, B>& b) {
    if (!s.vertex_reach) return s.thickness_m;
    const std::vector<double>& r = *s.vertex_reach;
    const MatX3& v = *s.reach_velocities;
    double fixed = 0.0, relative = 0.0;
    for (Index i : a) fixed = std::max(fixed, r[i]);
    for (Index j : b) fixed = std::max(fixed, r[j]);
    for (Index i : a)
        for (Index j : b) relative = std::max(relative, (v.row(i) - v.row(j)).squaredNorm());
    return std::min(s.thickness_m, s.reach_base_m + fixed + s.reach_time_s * std::sqrt(relative));
}

template <int K>
class NarrowPhase {
public:
    NarrowPhase(const CollisionMeshView<K>& a, const CollisionMeshView<K>& b, bool self, const DetectionSettings& s)
        : m_a(a), m_b(b), m_self(self), m_settings(s) {}

    // Vertex v of mesh `pv` against triangle f of mesh `pt`.
    static bool vertex_triangle(const CollisionMeshView<K>& pv, Index v, const CollisionMeshView<K>& pt, Index f,
                                const DetectionSettings& s, VertexTriangleContact& out, std::int64_t& filtered) {
        const auto& t = pt.primitives.triangles();
        const Index i = t(f, 0), j = t(f, 1), k = t(f, 2);
        if (s.mode == DetectionMode::proximity) {
            if (boxes_apart<1, 3>({row(pv.x0, v)}, {row(pt.x0, i), row(pt.x0, j), row(pt.x0, k)}, s.thickness_m))
                return false;
            const PointTriangleProximity r = point_triangle_proximity(row(pv.x0, v), row(pt.x0, i), row(pt.x0, j), row(pt.x0, k));
            if (!(r.distance <= s.thickness_m)) return false;
            out = {v, f, r.distance, 0.0, r.weights, r.normal};
            return true;
        }
        if (!vertex_triangle_may_collide(row(pv.x0, v), row(pt.x0, i), row(pt.x0, j), row(pt.x0, k), row(pv.x1, v),
                                         row(pt.x1, i), row(pt.x1, j), row(pt.x1, k), s.thickness_m)) {
            ++filtered;
            return false;
        }
        const auto r = vertex_triangle_ccd(row(pv.x0, v), row(pt.x0, i), row(pt.x0, j), row(pt.x0, k), row(pv.x1, v),
                                           row(pt.x1, i), row(pt.x1, j), row(pt.x1, k), s.thickness_m);
        if (!r) return false;
        out = {v, f, r->distance, r->toi, r->weights, r->normal};
        return true;
    }

    static bool edge_edge(const CollisionMeshView<K>& ma, Index ea, const CollisionMeshView<K>& mb, Index eb,
                          const DetectionSettings& s, EdgeEdgeContact& out, std::int64_t& filtered) {
        const auto& A = ma.primitives.edges()[ea];
        const auto& B = mb.primitives.edges()[eb];
        if (s.mode == DetectionMode::proximity) {
            // The pair's reach (pair_reach) is at least `least`; it is worked out only for a pair
            // farther apart than that.
            const double least = s.vertex_reach ? std::min(s.thickness_m, s.reach_base_m) : s.thickness_m;
            auto reach = [&] { return pair_reach<2, 2>(s, {A[0], A[1]}, {B[0], B[1]}); };
            const std::array<Vec3, 2> pa{row(ma.x0, A[0]), row(ma.x0, A[1])}, pb{row(mb.x0, B[0]), row(mb.x0, B[1])};
            if (boxes_apart<2, 2>(pa, pb, least) && boxes_apart<2, 2>(pa, pb, reach())) return false;
            const EdgeEdgeProximity r = edge_edge_proximity(pa[0], pa[1], pb[0], pb[1]);
            if (!(r.distance <= least) && !(r.distance <= reach())) return false;
            out = {ea, eb, r.distance, 0.0, r.weights, r.normal};
            return true;
        }
        if (!edge_edge_may_collide(row(ma.x0, A[0]), row(ma.x0, A[1]), row(mb.x0, B[0]), row(mb.x0, B[1]),
                                   row(ma.x1, A[0]), row(ma.x1, A[1]), row(mb.x1, B[0]), row(mb.x1, B[1]), s.thickness_m)) {
            ++filtered;
            return false;
        }
        const auto r = edge_edge_ccd(row(ma.x0, A[0]), row(ma.x0, A[1]), row(mb.x0, B[0]), row(mb.x0, B[1]),
                                     row(ma.x1, A[0]), row(ma.x1, A[1]), row(mb.x1, B[0]), row(mb.x1, B[1]), s.thickness_m);
        if (!r) return false;
        out = {ea, eb, r->distance, r->toi, r->weights, r->normal};
        return true;
    }

    // Each vertex-triangle and edge-edge pair lies in several overlapping triangle pairs (a vertex
    // in ~6 triangles, an edge in 2); it is tested only in its owner pair, the first triangle pair
    // (in incidence order) that holds it and that the traversal visits (for self: shares no
    // vertex).  The owner's bounding volumes contain the primitives, so it overlaps whenever the
    // pair is within the thickness: skipping the others loses nothing and saves ~4x the tests.
    // Self: the first triangle of vertex v that shares no vertex with triangle `other`; -1 if none.
    // (Two meshes: the vertex's first triangle, MeshPrimitives::first_features.)
    Index vertex_owner(const CollisionMeshView<K>& m, Index v, Index other) const {
        const auto [begin, end] = m.primitives.triangles_of_vertex(v);
        for (const Index* t = begin; t != end; ++t)
            if (m.primitives.disjoint(*t, other)) return *t;
        return -1;
    }
    // Whether self leaf pair (f, other), which share no vertex, owns the pair of f's vertex v and
    // triangle `other` (corners `other_corners`): answered from v's first triangle alone unless
    // that one touches `other`.
    bool owns_self_vertex(const CollisionMeshView<K>& m, Index v, Index f, Index other,
                          const std::array<Index, 3>& other_corners) const {
        const auto& first = m.primitives.first_triangle_of_vertex(v);
        if (first.triangle == f) return true;
        if (!corners_share_vertex(first.corners, other_corners)) return false;
        return vertex_owner(m, v, other) == f;
    }
    // Owner of the self edge pair (e in triangle te, e2 in triangle te2), e < e2: the first
    // disjoint (T1, T2) of triangles_of_edge(e) x triangles_of_edge(e2), most often the first pair.
    bool owns_self_edges(Index e, Index te, Index e2, Index te2) const {
        const auto& first = m_a.primitives.first_triangle_of_edge(e);
        const auto& first2 = m_a.primitives.first_triangle_of_edge(e2);
        if (!corners_share_vertex(first.corners, first2.corners)) return first.triangle == te && first2.triangle == te2;
        const auto [b1, end1] = m_a.primitives.triangles_of_edge(e);
        const auto [b2, end2] = m_a.primitives.triangles_of_edge(e2);
        for (const Index* t1 = b1; t1 != end1; ++t1)
            for (const Index* t2 = b2; t2 != end2; ++t2)
                if (m_a.primitives.disjoint(*t1, *t2)) return *t1 == te && *t2 == te2;
        return false;
    }

    void operator()(SlotOutput& o, Index f, Index g) const {
        using Masks = FeaturePairMasks;
        const Masks::Mask skip = m_self && m_settings.skipped_pairs ? m_settings.skipped_pairs->find(f, g) : Masks::Mask{0};
        if (skip) {
            ++o.skipped;
            if (skip == Masks::kAll) return;
        }
        const MatX3i& ta = m_a.primitives.triangles();
        const MatX3i& tb = m_b.primitives.triangles();
        // Two meshes: only the pair of the features' first triangles tests them.
        using P = MeshPrimitives;
        const std::uint8_t first_a = m_self ? 0xff : m_a.primitives.first_features(f);
        const std::uint8_t first_b = m_self ? 0xff : m_b.primitives.first_features(g);
        if (!m_self && !(first_a & P::kFirstCorners) && !(first_b & P::kFirstCorners) &&
            (!(first_a & P::kFirstEdges) || !(first_b & P::kFirstEdges)))
            return;
        // Proximity: the pair goes whole when one triangle lies beyond the other's plane; edge pairs
        // beyond their reach (DetectionSettings::vertex_reach) go when the triangles' boxes lie
        // farther apart than the largest reach their vertices allow (asked only of boxes apart by
        // more than the smallest reach there can be, min(thickness, reach_base_m)).
        bool edges_apart = false;
        if (m_settings.mode == DetectionMode::proximity) {
            const std::array<Vec3, 3> pf{row(m_a.x0, ta(f, 0)), row(m_a.x0, ta(f, 1)), row(m_a.x0, ta(f, 2))};
            const std::array<Vec3, 3> pg{row(m_b.x0, tb(g, 0)), row(m_b.x0, tb(g, 1)), row(m_b.x0, tb(g, 2))};
            if (triangles_beyond_planes(pf, pg, m_settings.thickness_m)) {
                ++o.separated;
                return;
            }
            if (m_settings.vertex_reach &&
                boxes_apart<3, 3>(pf, pg, std::min(m_settings.thickness_m, m_settings.reach_base_m))) {
                const double reach = pair_reach<3, 3>(m_settings, {ta(f, 0), ta(f, 1), ta(f, 2)}, {tb(g, 0), tb(g, 1), tb(g, 2)});
                edges_apart = reach < m_settings.thickness_m && boxes_apart<3, 3>(pf, pg, reach);
                o.filtered += edges_apart;
            }
        }
        const std::array<Index, 3> corners_f{ta(f, 0), ta(f, 1), ta(f, 2)}, corners_g{tb(g, 0), tb(g, 1), tb(g, 2)};
        VertexTriangleContact vt;
        for (int c = 0; c < 3; ++c) {
            const Index v = ta(f, c);
            if (m_settings.vertex_triangle && (first_a & P::first_corner(c)) &&
                !(skip & Masks::vertex_of_first(c)) && !(m_self && triangle_has_vertex(tb, g, v)) &&
                (!m_self || owns_self_vertex(m_a, v, f, g, corners_g))) {
                ++o.vt_tests;
                if (vertex_triangle(m_a, v, m_b, g, m_settings, vt, o.filtered)) o.contacts.vt.push_back(vt);
            }
            const Index w = tb(g, c);
            if ((m_self ? m_settings.vertex_triangle : m_settings.triangle_vertex) &&
                (first_b & P::first_corner(c)) && !(skip & Masks::vertex_of_second(c)) &&
                !(m_self && triangle_has_vertex(ta, f, w)) && (!m_self || owns_self_vertex(m_b, w, g, f, corners_f))) {
                ++o.vt_tests;
                if (vertex_triangle(m_b, w, m_a, f, m_settings, vt, o.filtered)) (m_self ? o.contacts.vt : o.contacts.tv).push_back(vt);
            }
        }
        if (!m_settings.edge_edge || edges_apart) return;
        EdgeEdgeContact ee;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) {
                if (skip & Masks::edges(i, j)) continue;
                Index ea = m_a.primitives.triangle_edges(f)[i], eb = m_b.primitives.triangle_edges(g)[j];
                if (m_self) {
                    if (edges_share_vertex(m_a.primitives.edges()[ea], m_a.primitives.edges()[eb])) continue;
                    const bool owned = ea < eb ? owns_self_edges(ea, f, eb, g) : owns_self_edges(eb, g, ea, f);
                    if (!owned) continue;
                    if (ea > eb) std::swap(ea, eb);
                } else if (!(first_a & P::first_edge(i)) || !(first_b & P::first_edge(j))) {
                    continue;
                }
                ++o.ee_tests;
                if (edge_edge(m_a, ea, m_b, eb, m_settings, ee, o.filtered)) o.contacts.ee.push_back(ee);
            }
    }

private:
    const CollisionMeshView<K>& m_a;
    const CollisionMeshView<K>& m_b;
    bool m_self;
    const DetectionSettings& m_settings;
};

template <int K>
void check_view(const CollisionMeshView<K>& v, const DetectionSettings& s, const char* which) {
    if (v.x0.rows() != v.bvh.num_vertices() || (s.mode == DetectionMode::continuous && v.x1.rows() != v.bvh.num_vertices()))
        throw std::invalid_argument(std::string("detect_contacts: positions of the ") + which +
                                    " mesh do not match its hierarchy's vertex count; pass #V x 3 arrays for the mesh the BVH was built on.");
    if (v.primitives.num_triangles() != v.bvh.num_triangles())
        throw std::invalid_argument(std::string("detect_contacts: the ") + which +
                                    " mesh's primitives and hierarchy were built from different triangle lists.");
    if (!(s.thickness_m >= 0.0)) throw std::invalid_argument("detect_contacts: thickness_m must be >= 0.");
    if (s.vertex_reach && (static_cast<Index>(s.vertex_reach->size()) != v.x0.rows() || !s.reach_velocities ||
                           s.reach_velocities->rows() != v.x0.rows()))
        throw std::invalid_argument("detect_contacts: vertex_reach and reach_velocities need one entry per vertex of the mesh (" +
                                    std::to_string(v.x0.rows()) + ").");
}

ContactSet merge(std::vector<SlotOutput>& slots, DetectionStats& s, const Parallelism& par) {
    const auto start = std::chrono::steady_clock::now();
    // Each slot sorts its own lists on its own thread and the sorted lists are merged: one serial
    // sort of everything was a fifth of a proximity pass at 2 threads (0.6 of 3.3 ms, the dress
    // against the body).  The merged lists are the same whatever the slots held.
    parallel_for(static_cast<Index>(slots.size()), par, [&](Index first, Index last) {
        for (Index i = first; i < last; ++i) sort_contacts(slots[i].contacts);
    }, 1);
    ContactSet out = std::move(slots[0].contacts);
    for (size_t i = 1; i < slots.size(); ++i) merge_sorted_contacts(out, slots[i].contacts);
    for (const SlotOutput& o : slots) {
        s.vertex_triangle_tests += o.vt_tests;
        s.edge_edge_tests += o.ee_tests;
        s.filtered_tests += o.filtered;
        s.skipped_pairs += o.skipped;
        s.separated_pairs += o.separated;
    }
    s.sort_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return out;
}

template <int K>
ContactSet run(const CollisionMeshView<K>& a, const CollisionMeshView<K>& b, bool self, const DetectionSettings& settings,
               WorkEstimate& estimate, DetectionStats* stats) {
    check_view(a, settings, "first");
    if (!self) check_view(b, settings, "second");
    if (!self && settings.vertex_reach)
        throw std::invalid_argument("detect_contacts: vertex_reach is for self passes (one mesh's vertices) only.");
    std::vector<SlotOutput> slots(std::max(1, settings.traversal.threads));
    const NarrowPhase<K> narrow(a, b, self, settings);
    const LeafVisitor visit = [&](int slot, Index f, Index g) { narrow(slots[slot], f, g); };
    DetectionStats s;
    const CurvatureCull* curvature = self ? settings.curvature : nullptr;
    if (curvature && curvature->num_nodes() != a.bvh.num_nodes())
        throw std::invalid_argument("detect_self_contacts: the curvature bounds were built for another hierarchy ("
                                    + std::to_string(curvature->num_nodes()) + " nodes, this one has " +
                                    std::to_string(a.bvh.num_nodes()) + "); build them from the same KDopBvh.");
    const FeaturePairMasks* skipped = self ? settings.skipped_pairs : nullptr;
    if (skipped && skipped->num_triangles() != a.primitives.num_triangles())
        throw std::invalid_argument("detect_self_contacts: skipped_pairs was built for " +
                                    std::to_string(skipped->num_triangles()) + " triangles, the mesh has " +
                                    std::to_string(a.primitives.num_triangles()) + ".");
    const RegionCull flat = curvature ? curvature->culling(settings.thickness_m) : RegionCull{};
    s.traversal = self ? traverse_self(a.bvh, settings.traversal, estimate, visit, curvature ? &flat : nullptr)
                       : traverse(a.bvh, b.bvh, settings.traversal, estimate, visit);
    ContactSet out = merge(slots, s, Parallelism{std::max(1, settings.traversal.threads)});
    if (stats) *stats = s;
    return out;
}

}  // namespace

template <int K>
ContactSet detect_contacts(const CollisionMeshView<K>& a, const CollisionMeshView<K>& b, const DetectionSettings& settings,
                           WorkEstimate& estimate, DetectionStats* stats) {
    return run<K>(a, b, false, settings, estimate, stats);
}

template <int K>
ContactSet detect_self_contacts(const CollisionMeshView<K>& a, const DetectionSettings& settings, WorkEstimate& estimate,
                                DetectionStats* stats) {
    return run<K>(a, a, true, settings, estimate, stats);
}

template <int K>
ContactSet detect_self_contacts_in(const CollisionMeshView<K>& a, const std::vector<TrianglePair>& candidates,
                                   const DetectionSettings& settings, DetectionStats* stats) {
    check_view(a, settings, "first");
    const auto start = std::chrono::steady_clock::now();
    const Parallelism par{std::max(1, settings.traversal.threads)};
    std::vector<SlotOutput> slots(par.threads);
    const NarrowPhase<K> narrow(a, a, true, settings);
    const Index n = static_cast<Index>(candidates.size());
    // Below ~256 pairs a team costs more than it saves.
    run_team(par, std::max<Index>(1, n / 256), [&](const Team& team) {
        const auto [begin, end] = team.share(n);
        for (Index i = begin; i < end; ++i) narrow(slots[team.thread()], candidates[i][0], candidates[i][1]);
    });
    DetectionStats s;
    s.traversal.leaf_tests = n;
    s.traversal.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ContactSet out = merge(slots, s, par);
    if (stats) *stats = s;
    return out;
}

template <int K>
ContactSet detect_pairs(const CollisionMeshView<K>& a, const CollisionMeshView<K>& b, const FeaturePairs& pairs,
                        const DetectionSettings& settings, DetectionStats* stats) {
    check_view(a, settings, "first");
    check_view(b, settings, "second");
    if (settings.vertex_reach && &a.primitives != &b.primitives)
        throw std::invalid_argument("detect_pairs: vertex_reach is for pairs of one mesh's features only.");
    const auto start = std::chrono::steady_clock::now();
    // Fixed blocks of pairs, each into its own list, joined in block order: the contacts keep the
    // pairs' order for any thread count.
    constexpr Index kBlock = 512;
    const std::array<const std::vector<std::array<Index, 2>>*, 3> lists{&pairs.vt, &pairs.tv, &pairs.ee};
    std::array<Index, 4> first_block{0, 0, 0, 0};
    for (int l = 0; l < 3; ++l)
        first_block[l + 1] = first_block[l] + (static_cast<Index>(lists[l]->size()) + kBlock - 1) / kBlock;
    std::vector<ContactSet> blocks(static_cast<size_t>(first_block[3]));
    std::vector<std::int64_t> filtered(blocks.size(), 0);
    parallel_for(first_block[3], Parallelism{std::max(1, settings.traversal.threads)}, [&](Index first, Index last) {
        VertexTriangleContact vt;
        EdgeEdgeContact ee;
        for (Index block = first; block < last; ++block) {
            const int l = block < first_block[1] ? 0 : (block < first_block[2] ? 1 : 2);
            const auto& list = *lists[l];
            const Index begin = (block - first_block[l]) * kBlock;
            const Index end = std::min(static_cast<Index>(list.size()), begin + kBlock);
            ContactSet& found = blocks[block];
            std::int64_t& dropped = filtered[block];
            for (Index k = begin; k < end; ++k) {
                const auto [p, q] = list[k];
                if (l == 0 && NarrowPhase<K>::vertex_triangle(a, p, b, q, settings, vt, dropped)) found.vt.push_back(vt);
                if (l == 1 && NarrowPhase<K>::vertex_triangle(b, p, a, q, settings, vt, dropped)) found.tv.push_back(vt);
                if (l == 2 && NarrowPhase<K>::edge_edge(a, p, b, q, settings, ee, dropped)) found.ee.push_back(ee);
            }
        }
    }, /*grain=*/2);
    ContactSet out;
    DetectionStats s;
    for (size_t block = 0; block < blocks.size(); ++block) {
        const ContactSet& found = blocks[block];
        out.vt.insert(out.vt.end(), found.vt.begin(), found.vt.end());
        out.tv.insert(out.tv.end(), found.tv.begin(), found.tv.end());
        out.ee.insert(out.ee.end(), found.ee.begin(), found.ee.end());
        s.filtered_tests += filtered[block];
    }
    if (stats) {
        s.vertex_triangle_tests = static_cast<std::int64_t>(pairs.vt.size() + pairs.tv.size());
        s.edge_edge_tests = static_cast<std::int64_t>(pairs.ee.size());
        s.traversal.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        *stats = s;
    }
    return out;
}

template <int K>
ContactSet detect_self_pairs(const CollisionMeshView<K>& a, const std::vector<std::array<Index, 2>>& vertex_triangle,
                             const std::vector<std::array<Index, 2>>& edge_edge, const DetectionSettings& settings) {
    return detect_pairs<K>(a, a, FeaturePairs{vertex_triangle, {}, edge_edge}, settings, nullptr);
}

template ContactSet detect_self_pairs<18>(const CollisionMeshView<18>&, const std::vector<std::array<Index, 2>>&,
                                          const std::vector<std::array<Index, 2>>&, const DetectionSettings&);
template ContactSet detect_self_pairs<26>(const CollisionMeshView<26>&, const std::vector<std::array<Index, 2>>&,
                                          const std::vector<std::array<Index, 2>>&, const DetectionSettings&);
template ContactSet detect_pairs<18>(const CollisionMeshView<18>&, const CollisionMeshView<18>&, const FeaturePairs&,
                                     const DetectionSettings&, DetectionStats*);
template ContactSet detect_pairs<26>(const CollisionMeshView<26>&, const CollisionMeshView<26>&, const FeaturePairs&,
                                     const DetectionSettings&, DetectionStats*);
template ContactSet detect_self_contacts_in<18>(const CollisionMeshView<18>&, const std::vector<TrianglePair>&,
                                                const DetectionSettings&, DetectionStats*);
template ContactSet detect_self_contacts_in<26>(const CollisionMeshView<26>&, const std::vector<TrianglePair>&,
                                                const DetectionSettings&, DetectionStats*);
template ContactSet detect_contacts<18>(const CollisionMeshView<18>&, const CollisionMeshView<18>&, const DetectionSettings&,
                                        WorkEstimate&, DetectionStats*);
template ContactSet detect_self_contacts<18>(const CollisionMeshView<18>&, const DetectionSettings&, WorkEstimate&, DetectionStats*);
template ContactSet detect_contacts<26>(const CollisionMeshView<26>&, const CollisionMeshView<26>&, const DetectionSettings&,
                                        WorkEstimate&, DetectionStats*);
template ContactSet detect_self_contacts<26>(const CollisionMeshView<26>&, const DetectionSettings&, WorkEstimate&, DetectionStats*);

}  // namespace muslin
