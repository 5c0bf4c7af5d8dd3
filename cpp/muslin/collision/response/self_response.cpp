#include "muslin/collision/response/self_response.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <sstream>

#include "muslin/collision/narrow_phase/detector.hpp"
#include "muslin/common/parallel.hpp"
#include "muslin/common/timer.hpp"

namespace muslin {

SelfContactResponse::SelfContactResponse(const SceneModel& model, const SelfCollisionSettings& settings,
                                         SharedClothBvh& bvh, double landing_band_m)
    : m_model(model),
      m_settings(settings),
      m_landing_band(landing_band_m),
      m_primitives(model.topology().triangles()),
      m_shared_bvh(bvh),
      m_bvh(bvh.bvh()) {
    m_settings.validate();
    const double thickness = m_settings.contact_distance_m, ccd = m_settings.ccd_thickness_fraction * thickness;
    if (!(std::isfinite(landing_band_m) && landing_band_m >= 0.0))
        throw std::invalid_argument("SelfContactResponse: the landing band must be a distance >= 0");
    if (bvh.proximity_margin() < 0.5 * (thickness + landing_band_m) || bvh.ccd_margin() < 0.5 * ccd)
        throw std::invalid_argument("SelfContactResponse: the shared cloth hierarchy's margins are below half the "
                                    "self-collision thicknesses; build it with margins >= (contact_distance_m + "
                                    "landing band) / 2 and "
                                    ">= ccd_thickness_fraction * contact_distance_m / 2.");
    for (Index c = 0; c < model.num_cloths(); ++c) {
        const double own = model.self_contact_distance(c);
        if (own > thickness)
            throw std::invalid_argument("cloth " + std::to_string(c) + " ('" + model.name(c) +
                                        "'): its self_contact_distance_m " + std::to_string(own) +
                                        " exceeds the simulator's " + std::to_string(thickness) +
                                        ": give the simulator the largest (Simulator(self_contact_distance_m=...))");
        m_cloth_distance.push_back(own < 0.0 ? thickness : own);
        m_uniform_distance = m_uniform_distance && m_cloth_distance.back() == thickness;
    }
    check_edge_lengths();
    const VecX& mass = model.vertex_mass();
    m_inverse_mass.resize(mass.size());
    for (Index i = 0; i < mass.size(); ++i)
        m_inverse_mass[i] = (model.free_mask()[i] && mass[i] > 0.0) ? 1.0 / mass[i] : 0.0;
    if (m_settings.proximity_by_approach && m_landing_band > 0.0) {
        // A pair outside the contact distance matters only to the springs, which take it when the
        // step's trial motion would bring it inside (self_penalty.cpp): its gap closes by h times the
        // relative normal velocity at v0, at most h max |v_i - v_j| over a vertex of each side (each
        // side's velocity is a convex combination of its vertices'), plus h^2 g where a participant is
        // pinned (two free sides fall alike).  So an edge pair is tested to 1.25 h max |v_i - v_j|
        // beyond the distance (a quarter for slack, as in the band itself), to the whole band where it
        // has a pinned vertex, and never beyond the band: as far as it can matter, never farther than
        // before, and the springs are the same (an edge pair's share is its own).  Vertex-triangle
        // pairs keep the whole band: a vertex's nearer pairs, springs or not, shade its farther ones
        // with the same normal (assign_spring_shares), so dropping one changed a ribbon's pile from
        // frame 64.  Edge pairs of layers resting or sliding together, 3-5.4 mm apart, are not tested.
        const double slack = 1e-3 * m_landing_band;  // weights that sum to 1 only to rounding
        m_approach_reach.resize(mass.size());
        for (Index i = 0; i < mass.size(); ++i) m_approach_reach[i] = m_inverse_mass[i] == 0.0 ? m_landing_band : slack;
    }

    find_culled_pairs();
    find_rest_close_pairs();
}

void SelfContactResponse::check_edge_lengths() const {
    // Edges far shorter than the contact distance put every vertex in contact with its whole
    // neighbourhood: tens of thousands of impacts a step and a step that takes minutes.
    const auto& edges = m_primitives.edges();
    if (edges.empty()) return;
    std::vector<double> length(edges.size());
    for (size_t e = 0; e < edges.size(); ++e)
        length[e] = (m_model.rest().row(edges[e][0]) - m_model.rest().row(edges[e][1])).norm();
    std::nth_element(length.begin(), length.begin() + length.size() / 2, length.end());
    const double median = length[length.size() / 2];
    const double distance = m_settings.contact_distance_m;
    if (median * kMaxContactPerEdge < distance) {
        std::ostringstream msg;
        msg << "self-collision: the cloth's median edge is " << median * 1e3 << " mm, less than 1/" << kMaxContactPerEdge
            << " of self_contact_distance_m = " << distance * 1e3
            << " mm, so every vertex would touch its own neighbourhood: use self_contact_distance_m <= "
            << median * kMaxContactPerEdge << " m, a coarser mesh (or a mesh in metres, not millimetres), or "
               "self_collision=False";
        throw std::invalid_argument(msg.str());
    }
}

ContactSet SelfContactResponse::detect_incremental(const CollisionMeshView<Bvh::k>& view, const DetectionSettings& ds,
                                                   DetectionStats& dstats) const {
    const auto start = std::chrono::steady_clock::now();
    const Index n = view.x1.rows();
    std::vector<char> moved(n, 0);
    for (Index i = 0; i < n; ++i) moved[i] = view.x1.row(i) != m_ccd_x1.row(i);
    const MatX3i& tris = m_primitives.triangles();
    auto touches = [&](Index f) { return moved[tris(f, 0)] || moved[tris(f, 1)] || moved[tris(f, 2)]; };
    // The queries of fixed blocks of triangles run in parallel, blocks handed out one at a time (the
    // moved triangles cluster where the contacts are), each block into its own list; the lists are
    // joined in block order and sorted, so the pairs do not depend on the threads.
    const Index num_triangles = m_primitives.num_triangles();
    constexpr Index kBlock = 256, kMinQueriesPerThread = 64;
    const Index num_blocks = (num_triangles + kBlock - 1) / kBlock;
    std::vector<std::vector<TrianglePair>> block_pairs(static_cast<size_t>(num_blocks));
    Index touched = 0;  // a team only where there are enough queries to share
    for (Index f = 0; f < num_triangles; ++f) touched += touches(f);
    std::atomic<Index> next_block{0};
    run_team(Parallelism{ds.traversal.threads}, std::min(num_blocks, touched / kMinQueriesPerThread), [&](const Team&) {
        for (Index block = next_block.fetch_add(1); block < num_blocks; block = next_block.fetch_add(1)) {
            std::vector<TrianglePair>& out = block_pairs[block];
            for (Index f = block * kBlock; f < std::min(num_triangles, (block + 1) * kBlock); ++f) {
                if (!touches(f)) continue;
                m_bvh.for_each_overlap(m_bvh.volume(m_bvh.leaf_of(f)), [&](Index g) {
                    if (m_primitives.disjoint(f, g)) out.push_back({std::min(f, g), std::max(f, g)});
                });
            }
        }
    });
    std::vector<TrianglePair> pairs;
    for (const auto& b : block_pairs) pairs.insert(pairs.end(), b.begin(), b.end());
    std::sort(pairs.begin(), pairs.end());
    pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
    const double query_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ContactSet cs = detect_self_contacts_in<Bvh::k>(view, pairs, ds, &dstats);
    dstats.traversal.seconds += query_seconds;
    // Contacts of the previous pass among unchanged vertices still hold; the re-tested pairs may
    // find some of them again with identical values, which the sort below removes.
    const auto sort_start = std::chrono::steady_clock::now();
    const auto& edges = m_primitives.edges();
    for (const VertexTriangleContact& c : m_ccd_last.vt)
        if (!moved[c.vertex] && !touches(c.triangle)) cs.vt.push_back(c);
    for (const EdgeEdgeContact& c : m_ccd_last.ee) {
        const auto& a = edges[c.edge_a];
        const auto& b = edges[c.edge_b];
        if (!moved[a[0]] && !moved[a[1]] && !moved[b[0]] && !moved[b[1]]) cs.ee.push_back(c);
    }
    sort_contacts(cs);
    dstats.sort_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - sort_start).count();
    return cs;
}

void SelfContactResponse::detect(const MatX3& x0, const MatX3& x1, bool continuous, const Parallelism& par,
                                 std::vector<Stencil>& out, CollisionStats& stats) {
    out.clear();
    const double thickness = continuous ? m_settings.ccd_thickness_fraction * m_settings.contact_distance_m
                                        : m_settings.contact_distance_m + m_landing_band;
    {
        ScopedTimer t(stats.coll_refit);
        const bool refitted = continuous ? m_shared_bvh.refit_swept(x0, x1, par) : m_shared_bvh.refit_static(x0, par);
        stats.cloth_refits += refitted;
    }
    DetectionSettings ds;
    ds.mode = continuous ? DetectionMode::continuous : DetectionMode::proximity;
    ds.thickness_m = thickness;
    ds.traversal = m_settings.traversal;
    ds.traversal.threads = par.threads;
    if (m_settings.curvature_culling) ds.curvature = &m_shared_bvh.curvature();
    if (!continuous) ds.skipped_pairs = &m_rest_neighbours;  // it drops their contacts anyway
    if (!continuous && !m_approach_reach.empty()) {
        ds.vertex_reach = &m_approach_reach;
        ds.reach_velocities = &m_approach_velocities;
        ds.reach_base_m = m_settings.contact_distance_m;
        ds.reach_time_s = m_approach_time;
    }
    DetectionStats dstats;
    const CollisionMeshView<Bvh::k> view{m_primitives, m_bvh, x0, x1};
    const bool incremental = continuous && m_ccd_valid && m_ccd_x0.rows() == x0.rows() && m_ccd_x0 == x0;
    ContactSet cs;
    if (!incremental) {
        cs = detect_self_contacts<Bvh::k>(view, ds, continuous ? m_ccd_estimate : m_proximity_estimate, &dstats);
    } else {
        cs = detect_incremental(view, ds, dstats);
    }
    // Proximity skips every rest-close pair (its traversal never tests them: m_rest_neighbours),
    // CCD the ones touching at rest (self_rest_close.cpp).
    if (continuous && !(m_rest_touching_vt.empty() && m_rest_touching_ee.empty())) {
        cs.vt.erase(std::remove_if(cs.vt.begin(), cs.vt.end(),
                                   [&](const VertexTriangleContact& c) { return rest_touching_vt(c.vertex, c.triangle); }),
                    cs.vt.end());
        cs.ee.erase(std::remove_if(cs.ee.begin(), cs.ee.end(),
                                   [&](const EdgeEdgeContact& c) { return rest_touching_ee(c.edge_a, c.edge_b); }),
                    cs.ee.end());
    }
    if (continuous) {
        m_ccd_valid = true;
        m_ccd_x0 = x0;
        m_ccd_x1 = x1;
        m_ccd_last = cs;
    }
    stats.add(dstats);
    ScopedTimer t(stats.coll_response);
    const MatX3i& tris = m_primitives.triangles();
    const auto& edges = m_primitives.edges();
    // The traversal's contacts, then those of the pairs its adjacent-triangle culling skips (in
    // their fixed order; each stage's list leaves out what it would drop, self_rest_close.cpp).
    const ContactSet culled = detect_self_pairs<Bvh::k>(view, continuous ? m_ccd_culled_vt : m_proximity_culled_vt,
                                                        continuous ? m_ccd_culled_ee : m_proximity_culled_ee, ds);
    out.reserve(cs.vt.size() + cs.ee.size() + culled.vt.size() + culled.ee.size());
    for (const ContactSet* set : {static_cast<const ContactSet*>(&cs), &culled}) {
        for (const VertexTriangleContact& k : set->vt) {
            out.push_back({{k.vertex, tris(k.triangle, 0), tris(k.triangle, 1), tris(k.triangle, 2)},
                           {1.0, -k.weights[0], -k.weights[1], -k.weights[2]},
                           k.normal,
                           k.distance});
            out.back().triangle = k.triangle;
        }
        for (const EdgeEdgeContact& k : set->ee) {
            const auto& a = edges[k.edge_a];
            const auto& b = edges[k.edge_b];
            const double s = k.weights[0], u = k.weights[1];
            out.push_back({{a[0], a[1], b[0], b[1]}, {1.0 - s, s, -(1.0 - u), -u}, k.normal, k.distance});
        }
    }
    if (!m_model.every_cloth_self_collides()) {
        // A cloth whose cloth-cloth switch is off takes part in no cloth-cloth contact (issue 14).
        auto left_out = [&](const Stencil& s) {
            for (Index v : s.vertex)
                if (!m_model.self_collides(m_model.cloth_of_vertex(v))) return true;
            return false;
        };
        out.erase(std::remove_if(out.begin(), out.end(), left_out), out.end());
    }
    if (!continuous) {
        if (springs_on()) assign_spring_shares(x0, out, par);
        // Each pair within its own cloths' distance (detection ran at the largest).
        for (Stencil& s : out) s.contact_distance = m_uniform_distance ? m_settings.contact_distance_m : pair_distance(s.vertex[0], s.vertex[3]);
        if (!m_uniform_distance)
            out.erase(std::remove_if(out.begin(), out.end(),
                                     [&](const Stencil& s) { return s.distance > s.contact_distance + m_landing_band; }),
                      out.end());
    }
    assign_friction(out);
    if (continuous) stats.impacts += static_cast<std::int64_t>(out.size());
}

void SelfContactResponse::set_approach_reach(const MatX3& v0, double h) {
    if (m_approach_reach.empty()) return;
    m_approach_velocities = v0;
    m_approach_time = 1.25 * h;
}

void SelfContactResponse::detect_proximity(const MatX3& x0, const MatX3& v0, double h, const Parallelism& par,
                                           CollisionStats& stats) {
    set_approach_reach(v0, h);
    detect(x0, x0, false, par, m_proximity, stats);
    // Within the contact distance (the landing band's pairs are candidates for the springs only).
    stats.self_contacts = static_cast<int>(std::count_if(m_proximity.begin(), m_proximity.end(),
                                                         [](const Stencil& s) { return s.distance <= s.contact_distance; }));
}

}  // namespace muslin
