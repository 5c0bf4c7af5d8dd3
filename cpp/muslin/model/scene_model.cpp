#include "muslin/model/scene_model.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace muslin {

namespace {

std::string cloth_label(const ClothDesc& c, size_t index) {
    return "cloth " + std::to_string(index) + " ('" + c.name + "')";
}

std::string number(double x) {
    std::ostringstream out;
    out << x;
    return out.str();
}

/// A per-vertex map is empty or has one finite value in [low, high] per vertex (low excluded when
/// `low_open`); `meaning` says what the values do, for the message.
void check_vertex_map(const VecX& map, const char* name, Index num_vertices, double low, double high, bool low_open,
                      const char* meaning) {
    if (map.size() == 0) return;
    if (map.size() != num_vertices)
        throw std::invalid_argument(std::string(name) + " has " + std::to_string(map.size()) +
                                    " values but the cloth has " + std::to_string(num_vertices) +
                                    " vertices: pass one value per vertex, in vertex order");
    for (Index i = 0; i < num_vertices; ++i) {
        const double v = map[i];
        const bool in_range = std::isfinite(v) && v <= high && (low_open ? v > low : v >= low);
        if (!in_range)
            throw std::invalid_argument(std::string(name) + "[" + std::to_string(i) + "] = " + number(v) +
                                        " is outside " + (low_open ? "(" : "[") + number(low) + ", " + number(high) +
                                        "] (" + meaning + ")");
    }
}

/// Per-triangle mean of a per-vertex map (empty stays empty).
std::vector<double> triangle_means(const VecX& map, const MatX3i& triangles) {
    std::vector<double> out;
    if (map.size() == 0) return out;
    out.resize(triangles.rows());
    for (Index f = 0; f < triangles.rows(); ++f)
        out[f] = (map[triangles(f, 0)] + map[triangles(f, 1)] + map[triangles(f, 2)]) / 3.0;
    return out;
}

/// The maps of all cloths concatenated (empty when no cloth has one).
VecX concatenate(const std::vector<ClothDesc>& cloths, const VecX ClothDesc::*map, Index nv) {
    bool any = false;
    for (const ClothDesc& c : cloths) any = any || (c.*map).size() != 0;
    if (!any) return VecX();
    VecX out = VecX::Ones(nv);
    Index at = 0;
    for (const ClothDesc& c : cloths) {
        if ((c.*map).size() != 0) out.segment(at, c.rest.rows()) = c.*map;
        at += static_cast<Index>(c.rest.rows());
    }
    return out;
}

/// Seam pairs name two different existing vertices, each pair once (either order).
void check_seam_pairs(const ClothDesc& cloth, Index n) {
    if (!(std::isfinite(cloth.seam_stiffness_n_m) && cloth.seam_stiffness_n_m > 0.0 && cloth.seam_stiffness_n_m <= 1e9))
        throw std::invalid_argument("seam_stiffness must be in (0, 1e9] N/m (e.g. 20); got " +
                                    number(cloth.seam_stiffness_n_m));
    std::vector<std::array<Index, 2>> sorted;
    for (size_t k = 0; k < cloth.seam_pairs.size(); ++k) {
        const auto& p = cloth.seam_pairs[k];
        for (Index v : p)
            if (v < 0 || v >= n)
                throw std::invalid_argument("seam pair " + std::to_string(k) + " names vertex " + std::to_string(v) +
                                            ", which is out of range [0, " + std::to_string(n) +
                                            "): sew existing vertices only");
        if (p[0] == p[1])
            throw std::invalid_argument("seam pair " + std::to_string(k) + " joins vertex " + std::to_string(p[0]) +
                                        " to itself: sew two different vertices");
        sorted.push_back({std::min(p[0], p[1]), std::max(p[0], p[1])});
    }
    std::sort(sorted.begin(), sorted.end());
    const auto twice = std::adjacent_find(sorted.begin(), sorted.end());
    if (twice != sorted.end())
        throw std::invalid_argument("the seams sew vertices " + std::to_string((*twice)[0]) + " and " +
                                    std::to_string((*twice)[1]) + " together twice: list each pair once");
}

/// Every cloth's per-triangle warp directions concatenated (zero rows: the default); empty when no
/// cloth gives any.
std::vector<Vec3> scene_warp(const std::vector<ClothDesc>& cloths) {
    std::vector<Vec3> out;
    bool any = false;
    for (const ClothDesc& c : cloths) {
        std::vector<Vec3> own = warp_directions(c.rest, c.triangles, c.warp_direction, c.uv);
        any = any || !own.empty();
        if (own.empty()) own.assign(c.triangles.rows(), Vec3::Zero());
        out.insert(out.end(), own.begin(), own.end());
    }
    if (!any) out.clear();
    return out;
}

std::vector<double> as_vector(const VecX& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

}  // namespace

void SceneModel::check_collider_indices(Index num_colliders) const {
    for (Index c = 0; c < num_cloths(); ++c) {
        if (m_cloth_sees_all[c]) continue;
        for (Index k : m_cloth_colliders[c])
            if (k < 0 || k >= num_colliders)
                throw std::invalid_argument("cloth " + std::to_string(c) + " ('" + m_names[c] +
                                            "'): its collision collection names collider " + std::to_string(k) +
                                            " but the scene has " + std::to_string(num_colliders) +
                                            " colliders (0 to " + std::to_string(num_colliders - 1) + ")");
    }
}

SceneModel::SceneModel(const std::vector<ClothDesc>& cloths) {
    if (cloths.empty()) throw std::invalid_argument("a simulation needs at least one cloth");
    Index nv = 0, nf = 0;
    m_offsets.push_back(0);
    m_pin_offsets.push_back(0);
    for (size_t c = 0; c < cloths.size(); ++c) {
        const ClothDesc& cloth = cloths[c];
        const std::string label = cloth_label(cloth, c);
        try {
            cloth.material.validate();
            // Topology validates indices, degeneracy and duplicates per cloth, with local indices.
            const Topology local(static_cast<Index>(cloth.rest.rows()), cloth.triangles);
            if (!cloth.rest.allFinite()) {
                Index bad = 0;
                while (cloth.rest.row(bad).allFinite()) ++bad;
                throw std::invalid_argument("vertex " + std::to_string(bad) +
                                            " has a NaN or infinite coordinate: fix the input positions");
            }
            if (cloth.positions.size() != 0) {
                if (cloth.positions.rows() != cloth.rest.rows())
                    throw std::invalid_argument("the initial positions have " + std::to_string(cloth.positions.rows()) +
                                                " rows but the rest shape has " + std::to_string(cloth.rest.rows()) +
                                                ": pass one initial position per rest vertex, in the same order");
                if (!cloth.positions.allFinite()) {
                    Index bad = 0;
                    while (cloth.positions.row(bad).allFinite()) ++bad;
                    throw std::invalid_argument("initial position " + std::to_string(bad) +
                                                " has a NaN or infinite coordinate: fix the input positions");
                }
            }
            const Index n = static_cast<Index>(cloth.rest.rows());
            check_vertex_map(cloth.membrane_scale, "membrane_scale", n, 0.0, 1000.0, false,
                             "a factor on the membrane stiffness, 1: the material's");
            check_vertex_map(cloth.bending_scale, "bending_scale", n, 0.0, 1000.0, false,
                             "a factor on the bending stiffness, 1: the material's");
            check_vertex_map(cloth.mass_scale, "mass_scale", n, 0.0, 1000.0, true,
                             "a factor on the vertex mass, 1: the material's; it must stay positive");
            check_vertex_map(cloth.rest_length_scale, "rest_length_scale", n, 0.25, 4.0, false,
                             "a factor on the rest lengths: 0.9 shrinks by 10%, 1.1 extends by 10%");
            if (!cloth.pin_weights.empty() && cloth.pin_weights.size() != cloth.pinned.size())
                throw std::invalid_argument("pin_weights has " + std::to_string(cloth.pin_weights.size()) +
                                            " values but " + std::to_string(cloth.pinned.size()) +
                                            " vertices are pinned: pass one weight per pinned vertex, in the same order");
            for (size_t k = 0; k < cloth.pin_weights.size(); ++k) {
                const double w = cloth.pin_weights[k];
                if (!(std::isfinite(w) && w >= 0.0 && w <= 1.0))
                    throw std::invalid_argument("pin_weights[" + std::to_string(k) + "] = " + number(w) +
                                                " is outside [0, 1] (1: an exact pin, below 1 a spring of weight x "
                                                "pin_stiffness, 0: free)");
            }
            if (!(std::isfinite(cloth.pin_stiffness_n_m) && cloth.pin_stiffness_n_m > 0.0 &&
                  cloth.pin_stiffness_n_m <= 1e9))
                throw std::invalid_argument("pin_stiffness must be in (0, 1e9] N/m (e.g. 100); got " +
                                            number(cloth.pin_stiffness_n_m));
            if (cloth.triangle_rest.size() != 0 && cloth.triangle_rest.rows() != 3 * cloth.triangles.rows())
                throw std::invalid_argument("triangle_rest has " + std::to_string(cloth.triangle_rest.rows()) +
                                            " rows but the cloth has " + std::to_string(cloth.triangles.rows()) +
                                            " triangles: pass three rest corners per triangle");
            check_seam_pairs(cloth, n);
            // Rejects bad warp directions / UVs, and zero-area rest triangles, reported with the
            // cloth's own triangle index.
            const MembraneEnergy check(local, cloth.rest, {cloth.material},
                                       std::vector<Index>(cloth.triangles.rows(), 0), {}, {},
                                       warp_directions(cloth.rest, cloth.triangles, cloth.warp_direction, cloth.uv),
                                       cloth.triangle_rest);
            // Rejects curved rest shapes whose triangles are wound inconsistently.
            const BendingEnergy check_bending(local, cloth.rest, {cloth.material},
                                              std::vector<Index>(cloth.triangles.rows(), 0), {},
                                              std::vector<char>(n, cloth.flat_bending_rest ? 1 : 0));
        } catch (const std::invalid_argument& e) {
            throw std::invalid_argument(label + ": " + e.what());
        }
        std::vector<char> seen(cloth.rest.rows(), 0);
        for (size_t j = 0; j < cloth.pinned.size(); ++j) {
            const Index p = cloth.pinned[j];
            if (p < 0 || p >= cloth.rest.rows())
                throw std::invalid_argument(label + ": pinned index " + std::to_string(p) + " is out of range [0, " +
                                            std::to_string(cloth.rest.rows()) + "): pin existing vertices only");
            if (seen[p])
                throw std::invalid_argument(label + ": pinned index " + std::to_string(p) +
                                            " is listed twice: pass each pinned vertex once");
            seen[p] = 1;
            const double w = cloth.pin_weights.empty() ? 1.0 : cloth.pin_weights[j];
            if (w > 0.0 && w < 1.0)
                m_soft_pins.push_back({nv + p, static_cast<Index>(m_pinned.size()), w * cloth.pin_stiffness_n_m});
            m_pinned.push_back(nv + p);
            m_pin_weight.push_back(w);
        }
        if (!(cloth.friction < 0.0 || (std::isfinite(cloth.friction) && cloth.friction <= 10.0)))
            throw std::invalid_argument(label + ": friction must be in [0, 10] (e.g. 0.3), or negative for none; got " +
                                        std::to_string(cloth.friction));
        std::vector<Index> seen_colliders = cloth.colliders;
        std::sort(seen_colliders.begin(), seen_colliders.end());
        if (std::adjacent_find(seen_colliders.begin(), seen_colliders.end()) != seen_colliders.end())
            throw std::invalid_argument(label + ": its collision collection lists a collider twice: list each once");
        m_cloth_colliders.push_back(std::move(seen_colliders));
        m_cloth_sees_all.push_back(cloth.collides_with_all ? 1 : 0);
        if (!(std::isfinite(cloth.pressure_pa) && std::abs(cloth.pressure_pa) <= 1e6))
            throw std::invalid_argument(label + ": pressure must be a gauge pressure in [-1e6, 1e6] Pa (e.g. 200); got " +
                                        number(cloth.pressure_pa));
        m_pressure.push_back(cloth.pressure_pa);
        m_self_collides.push_back(cloth.self_collision ? 1 : 0);
        if (!(cloth.self_contact_distance_m < 0.0 ||
              (std::isfinite(cloth.self_contact_distance_m) && cloth.self_contact_distance_m > 0.0 &&
               cloth.self_contact_distance_m <= 1.0)))
            throw std::invalid_argument(label + ": self_contact_distance_m must be in (0, 1] metres (e.g. 0.001), or "
                                        "negative for the simulator's; got " +
                                        std::to_string(cloth.self_contact_distance_m));
        m_self_distance.push_back(cloth.self_contact_distance_m);
        m_names.push_back(cloth.name);
        m_materials.push_back(cloth.material);
        m_cloth_friction.push_back(cloth.friction);
        m_cloth_of_vertex.insert(m_cloth_of_vertex.end(), cloth.rest.rows(), static_cast<Index>(c));
        nv += static_cast<Index>(cloth.rest.rows());
        nf += static_cast<Index>(cloth.triangles.rows());
        m_offsets.push_back(nv);
        m_pin_offsets.push_back(static_cast<Index>(m_pinned.size()));
    }

    m_rest.resize(nv, 3);
    m_initial.resize(nv, 3);
    MatX3i triangles(nf, 3);
    m_triangle_material.resize(nf);
    Index f_at = 0;
    for (size_t c = 0; c < cloths.size(); ++c) {
        const ClothDesc& cloth = cloths[c];
        m_rest.middleRows(m_offsets[c], cloth.rest.rows()) = cloth.rest;
        m_initial.middleRows(m_offsets[c], cloth.rest.rows()) = cloth.positions.size() ? cloth.positions : cloth.rest;
        triangles.middleRows(f_at, cloth.triangles.rows()) = cloth.triangles.array() + m_offsets[c];
        for (Index f = 0; f < cloth.triangles.rows(); ++f) m_triangle_material[f_at + f] = static_cast<Index>(c);
        f_at += static_cast<Index>(cloth.triangles.rows());
    }
    m_topology = std::make_unique<Topology>(nv, triangles);
    m_free_mask.assign(nv, 1);
    for (size_t k = 0; k < m_pinned.size(); ++k)
        if (is_exact_pin(k)) m_free_mask[m_pinned[k]] = 0;

    const VecX membrane_scale = concatenate(cloths, &ClothDesc::membrane_scale, nv);
    const VecX bending_scale = concatenate(cloths, &ClothDesc::bending_scale, nv);
    const VecX mass_scale = concatenate(cloths, &ClothDesc::mass_scale, nv);
    m_rest_length_scale = concatenate(cloths, &ClothDesc::rest_length_scale, nv);
    // Seams: each cloth's pairs (global) and welded garments' own rest triangles and flat bending.
    MatX3 triangle_rest;
    std::vector<char> flat_bending_rest(nv, 0);
    {
        std::vector<std::array<Index, 2>> seam_pairs;
        std::vector<double> seam_stiffness;
        bool any_triangle_rest = false;
        for (const ClothDesc& c : cloths) any_triangle_rest = any_triangle_rest || c.triangle_rest.size() != 0;
        if (any_triangle_rest) triangle_rest.resize(3 * nf, 3);
        Index at = 0;
        for (size_t c = 0; c < cloths.size(); ++c) {
            const ClothDesc& cloth = cloths[c];
            for (const auto& p : cloth.seam_pairs) {
                seam_pairs.push_back({p[0] + m_offsets[c], p[1] + m_offsets[c]});
                seam_stiffness.push_back(cloth.seam_stiffness_n_m);
            }
            const Index nfc = static_cast<Index>(cloth.triangles.rows());
            if (any_triangle_rest)
                for (Index f = 0; f < nfc; ++f)
                    for (int k = 0; k < 3; ++k)
                        triangle_rest.row(3 * (at + f) + k) = cloth.triangle_rest.size() != 0
                                                                  ? Vec3(cloth.triangle_rest.row(3 * f + k))
                                                                  : Vec3(cloth.rest.row(cloth.triangles(f, k)));
            if (cloth.flat_bending_rest)
                std::fill(flat_bending_rest.begin() + m_offsets[c], flat_bending_rest.begin() + m_offsets[c + 1], 1);
            at += nfc;
        }
        m_seams = SeamSprings(std::move(seam_pairs), std::move(seam_stiffness));
    }
    m_membrane = std::make_unique<MembraneEnergy>(*m_topology, m_rest, m_materials, m_triangle_material,
                                                  triangle_means(membrane_scale, triangles),
                                                  triangle_means(m_rest_length_scale, triangles), scene_warp(cloths),
                                                  triangle_rest);
    m_bending = std::make_unique<BendingEnergy>(*m_topology, m_rest, m_materials, m_triangle_material,
                                                as_vector(bending_scale), flat_bending_rest);
    if (m_rest_length_scale.size() == 0) m_rest_length_scale = VecX::Ones(nv);

    m_vertex_mass = VecX::Zero(nv);
    m_vertex_area = VecX::Zero(nv);
    const auto& areas = m_membrane->rest_areas();
    for (Index f = 0; f < nf; ++f) {
        const double rho = m_materials[m_triangle_material[f]].density_kg_m2;
        for (int k = 0; k < 3; ++k) {
            m_vertex_mass[triangles(f, k)] += rho * areas[f] / 3.0;
            m_vertex_area[triangles(f, k)] += areas[f] / 3.0;
        }
    }
    if (mass_scale.size() != 0) m_vertex_mass = m_vertex_mass.cwiseProduct(mass_scale);
}

}  // namespace muslin
