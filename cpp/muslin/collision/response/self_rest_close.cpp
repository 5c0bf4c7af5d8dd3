// Cloth-cloth response: the pairs the stages treat apart from the traversal's contacts, found once
// from the topology and the rest shape.
#include <algorithm>
#include <cstdint>

#include "muslin/collision/narrow_phase/proximity.hpp"
#include "muslin/collision/response/self_response.hpp"
#include "muslin/mesh/adjacency.hpp"

namespace muslin {

void SelfContactResponse::find_culled_pairs() {
    const MatX3i& tris = m_primitives.triangles();
    const Index nv = m_model.num_vertices();
    auto triangles_of_vertex = [&](Index v) {
        const auto [begin, end] = m_primitives.triangles_of_vertex(v);
        return std::vector<Index>(begin, end);
    };
    auto triangles_of_edge = [&](Index e) {
        const auto [begin, end] = m_primitives.triangles_of_edge(e);
        return std::vector<Index>(begin, end);
    };
    // Triangles within one triangle of the given triangles' vertices (sorted, unique).
    auto near = [&](const std::vector<Index>& faces) {
        std::vector<Index> out;
        for (Index f : faces)
            for (int c = 0; c < 3; ++c) {
                const auto [begin, end] = m_primitives.triangles_of_vertex(tris(f, c));
                out.insert(out.end(), begin, end);
            }
        std::sort(out.begin(), out.end());
        out.erase(std::unique(out.begin(), out.end()), out.end());
        return out;
    };
    for (Index v = 0; v < nv; ++v) {
        const std::vector<Index> own = triangles_of_vertex(v);
        for (Index t : near(own)) {
            if (triangle_has_vertex(tris, t, v)) continue;
            bool tested = false;
            for (Index f : own) tested = tested || m_primitives.disjoint(f, t);
            if (!tested) m_culled_vt.push_back({v, t});
        }
    }
    const auto& edges = m_primitives.edges();
    for (Index e = 0; e < static_cast<Index>(edges.size()); ++e) {
        const std::vector<Index> own = triangles_of_edge(e);
        std::vector<Index> others;
        for (Index t : near(own))
            for (int k = 0; k < 3; ++k) others.push_back(m_primitives.triangle_edges(t)[k]);
        std::sort(others.begin(), others.end());
        others.erase(std::unique(others.begin(), others.end()), others.end());
        for (Index o : others) {
            if (o <= e || edges_share_vertex(edges[e], edges[o])) continue;
            const std::vector<Index> other_own = triangles_of_edge(o);
            bool tested = false;
            for (Index f : own)
                for (Index g : other_own) tested = tested || m_primitives.disjoint(f, g);
            if (!tested) m_culled_ee.push_back({e, o});
        }
    }
}

void SelfContactResponse::find_rest_close_pairs() {
    // Pairs already within the contact distance in the rest shape (fine meshes: a vertex and a
    // triangle of its 2-ring can be closer than 3 mm) are neighbours, not contacts: repelling them
    // would push the cloth apart in its own plane.  They are left out of the repulsion; CCD still
    // keeps them from crossing, except for pairs that touch at rest (within the CCD thickness:
    // unwelded seams, coincident layers, slivers).  CCD would report those as an impact in every
    // step and the fail-safe would freeze them into a rigid zone, so they are left out of every
    // stage, and the cloth moves as if the seam were welded.  Only within one cloth: two cloths
    // modelled close together (a lining, sheets stacked on a bed) are layers that must be kept
    // apart, not neighbours.
    const double touching = m_settings.ccd_thickness_fraction * m_settings.contact_distance_m;
    const MatX3& rest = m_model.rest();
    const MatX3i& tris = m_primitives.triangles();
    const auto& edges = m_primitives.edges();
    m_shared_bvh.refit_static(rest, Parallelism{});
    DetectionSettings ds;
    ds.thickness_m = m_settings.contact_distance_m + m_landing_band;
    WorkEstimate scratch;
    const ContactSet close = detect_self_contacts<Bvh::k>({m_primitives, m_bvh, rest, rest}, ds, scratch);
    // A pair is rest-close within its own cloths' distance (the detection ran at the largest).
    auto same_cloth = [&](Index a, Index b) { return m_model.cloth_of_vertex(a) == m_model.cloth_of_vertex(b); };
    // Pairs in the landing band (beyond the contact distance, within its reach) are neighbours
    // only where their closest points are not face-on (a fine mesh's 2-ring, in its own plane); a
    // layer modelled just beyond the distance above another (a fold) keeps its springs.
    auto add_vt = [&](Index v, Index f, double distance, const Vec3& w) {
        if (!same_cloth(v, tris(f, 0))) return;
        if (distance > pair_distance(v, tris(f, 0)) &&
            (distance > pair_distance(v, tris(f, 0)) + m_landing_band || (is_inside_feature(w[0]) && is_inside_feature(w[1]) && is_inside_feature(w[2]))))
            return;
        m_rest_close_vt.push_back({v, f});
        if (distance <= touching) m_rest_touching_vt.push_back({v, f});
    };
    auto add_ee = [&](Index a, Index b, double distance, double s, double u) {
        if (!same_cloth(edges[a][0], edges[b][0])) return;
        const double own = pair_distance(edges[a][0], edges[b][0]);
        if (distance > own && (distance > own + m_landing_band || (is_inside_feature(s) && is_inside_feature(u)))) return;
        m_rest_close_ee.push_back({a, b});
        if (distance <= touching) m_rest_touching_ee.push_back({a, b});
    };
    for (const VertexTriangleContact& c : close.vt) add_vt(c.vertex, c.triangle, c.distance, c.weights);
    for (const EdgeEdgeContact& c : close.ee) add_ee(c.edge_a, c.edge_b, c.distance, c.weights[0], c.weights[1]);
    auto p = [&](Index i) { return Vec3(rest.row(i).transpose()); };
    for (const auto& [v, f] : m_culled_vt) {
        const PointTriangleProximity r = point_triangle_proximity(p(v), p(tris(f, 0)), p(tris(f, 1)), p(tris(f, 2)));
        if (r.distance <= ds.thickness_m) add_vt(v, f, r.distance, r.weights);
    }
    for (const auto& [ea, eb] : m_culled_ee) {
        const EdgeEdgeProximity r = edge_edge_proximity(p(edges[ea][0]), p(edges[ea][1]), p(edges[eb][0]), p(edges[eb][1]));
        if (r.distance <= ds.thickness_m) add_ee(ea, eb, r.distance, r.weights[0], r.weights[1]);
    }
    for (auto* pairs : {&m_rest_close_vt, &m_rest_close_ee, &m_rest_touching_vt, &m_rest_touching_ee}) {
        std::sort(pairs->begin(), pairs->end());
        pairs->erase(std::unique(pairs->begin(), pairs->end()), pairs->end());
    }
    // Each stage's culled pairs, without the ones it would drop after testing them.
    auto keep = [](const std::vector<std::array<Index, 2>>& pairs, auto&& left_out) {
        std::vector<std::array<Index, 2>> kept;
        for (const auto& [a, b] : pairs)
            if (!left_out(a, b)) kept.push_back({a, b});
        return kept;
    };
    m_proximity_culled_vt = keep(m_culled_vt, [&](Index v, Index f) { return rest_close_vt(v, f); });
    m_proximity_culled_ee = keep(m_culled_ee, [&](Index a, Index b) { return rest_close_ee(a, b); });
    m_ccd_culled_vt = keep(m_culled_vt, [&](Index v, Index f) { return rest_touching_vt(v, f); });
    m_ccd_culled_ee = keep(m_culled_ee, [&](Index a, Index b) { return rest_touching_ee(a, b); });
    find_rest_neighbours();
}

void SelfContactResponse::find_rest_neighbours() {
    // Each rest-close pair sets its bit in every triangle pair (sharing no vertex) that holds it:
    // (packed triangle pair, bit) entries, sorted and or-ed per pair.
    using Masks = FeaturePairMasks;
    std::vector<std::pair<std::uint64_t, Masks::Mask>> bits;
    auto add = [&](Index f, Index g, Masks::Mask f_first, Masks::Mask g_first) {
        if (!m_primitives.disjoint(f, g)) return;
        const bool in_order = f < g;
        bits.push_back({in_order ? pack_pair(f, g) : pack_pair(g, f), in_order ? f_first : g_first});
    };
    const MatX3i& tris = m_primitives.triangles();
    auto corner = [&](Index f, Index v) { return tris(f, 0) == v ? 0 : (tris(f, 1) == v ? 1 : 2); };
    auto side = [&](Index f, Index e) {
        const auto& edges = m_primitives.triangle_edges(f);
        return edges[0] == e ? 0 : (edges[1] == e ? 1 : 2);
    };
    for (const auto& [v, g] : m_rest_close_vt) {
        const auto [begin, end] = m_primitives.triangles_of_vertex(v);
        for (const Index* f = begin; f != end; ++f) {
            const int c = corner(*f, v);
            add(*f, g, Masks::vertex_of_first(c), Masks::vertex_of_second(c));
        }
    }
    for (const auto& [a, b] : m_rest_close_ee) {
        const auto [begin_a, end_a] = m_primitives.triangles_of_edge(a);
        const auto [begin_b, end_b] = m_primitives.triangles_of_edge(b);
        for (const Index* f = begin_a; f != end_a; ++f)
            for (const Index* g = begin_b; g != end_b; ++g) {
                const int i = side(*f, a), j = side(*g, b);
                add(*f, *g, Masks::edges(i, j), Masks::edges(j, i));
            }
    }
    std::sort(bits.begin(), bits.end());
    std::vector<std::pair<std::array<Index, 2>, Masks::Mask>> masks;
    for (size_t k = 0; k < bits.size(); ++k) {
        const std::array<Index, 2> pair{static_cast<Index>(bits[k].first >> 32), static_cast<Index>(bits[k].first & 0xffffffffu)};
        if (!masks.empty() && masks.back().first == pair)
            masks.back().second |= bits[k].second;
        else
            masks.push_back({pair, bits[k].second});
    }
    m_rest_neighbours = FeaturePairMasks(std::move(masks), m_primitives.num_triangles());
}

}  // namespace muslin
