#include "muslin/model/scene_model.hpp"

#include <cmath>
#include <stdexcept>

namespace muslin {

namespace {

std::string cloth_label(const ClothDesc& c, size_t index) {
    return "cloth " + std::to_string(index) + " ('" + c.name + "')";
}

}  // namespace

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
            // Rejects zero-area rest triangles, reported with the cloth's own triangle index.
            const MembraneEnergy check(local, cloth.rest, {cloth.material},
                                       std::vector<Index>(cloth.triangles.rows(), 0));
            // Rejects curved rest shapes whose triangles are wound inconsistently.
            const BendingEnergy check_bending(local, cloth.rest, {cloth.material},
                                              std::vector<Index>(cloth.triangles.rows(), 0));
        } catch (const std::invalid_argument& e) {
            throw std::invalid_argument(label + ": " + e.what());
        }
        std::vector<char> seen(cloth.rest.rows(), 0);
        for (Index p : cloth.pinned) {
            if (p < 0 || p >= cloth.rest.rows())
                throw std::invalid_argument(label + ": pinned index " + std::to_string(p) + " is out of range [0, " +
                                            std::to_string(cloth.rest.rows()) + "): pin existing vertices only");
            if (seen[p])
                throw std::invalid_argument(label + ": pinned index " + std::to_string(p) +
                                            " is listed twice: pass each pinned vertex once");
            seen[p] = 1;
            m_pinned.push_back(nv + p);
        }
        if (!(cloth.friction < 0.0 || (std::isfinite(cloth.friction) && cloth.friction <= 10.0)))
            throw std::invalid_argument(label + ": friction must be in [0, 10] (e.g. 0.3), or negative for none; got " +
                                        std::to_string(cloth.friction));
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
    for (Index p : m_pinned) m_free_mask[p] = 0;

    m_membrane = std::make_unique<MembraneEnergy>(*m_topology, m_rest, m_materials, m_triangle_material);
    m_bending = std::make_unique<BendingEnergy>(*m_topology, m_rest, m_materials, m_triangle_material);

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
}

}  // namespace muslin
