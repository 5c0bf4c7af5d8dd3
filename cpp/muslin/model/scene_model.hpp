#pragma once
#include <algorithm>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "muslin/mesh/topology.hpp"
#include "muslin/model/bending.hpp"
#include "muslin/model/material.hpp"
#include "muslin/model/membrane.hpp"
#include "muslin/model/seam_springs.hpp"
#include "muslin/model/warp_direction.hpp"

namespace muslin {

/// One cloth as the user gives it: rest mesh, material and pinned vertex indices (user order),
/// and where it starts.
///
/// Soft pins (issue 14): pin k has weight pin_weights[k] in [0, 1].  Weight 1 is an exact pin (its
/// unknowns are filtered out of the solve, it lands on its target); a weight w in [0, 1) is a goal
/// spring of stiffness k = w * pin_stiffness_n_m pulling the vertex to its target, inside the
/// implicit solve (a diagonal term, see SceneModel::soft_pins); weight 0 leaves the vertex free.
///
/// Per-vertex maps (#V each; empty: 1 everywhere), scales of the material per element:
///  - membrane_scale: the membrane stiffness of a triangle, scaled by the mean of its corners' values;
///  - bending_scale: the bending stiffness B_i of each vertex's bending row;
///  - mass_scale: each vertex's lumped mass;
///  - rest_length_scale: the rest shape, per element: a triangle's rest edges (and the strain
///    limit's rest edge lengths) scaled by the mean of its corners' values, so a waistband of 0.9
///    rests 10% shorter (shrink) and 1.1 rests 10% longer (extend).  Bending is still measured
///    against the unscaled rest shape's curvature; masses stay those of the unscaled shape (the
///    same fabric, tightened).
struct ClothDesc {
    MatX3 rest;             ///< #V x 3, metres: the shape the membrane and bending measure against
    MatX3i triangles;       ///< #F x 3
    Material material;
    std::vector<Index> pinned;
    std::string name = "cloth";
    /// Coulomb coefficient of this cloth against colliders and other cloths; negative: none of its
    /// own, each collider's friction applies alone (see SceneModel::friction_with) and cloth-cloth
    /// contact is frictionless (SceneModel::friction_between).
    double friction = -1.0;
    /// #V x 3 initial positions, metres; empty: the cloth starts at its rest shape.
    MatX3 positions;
    /// Collision collection: the indices of the colliders this cloth collides with (the others it
    /// passes through), used when `collides_with_all` is false.
    std::vector<Index> colliders;
    bool collides_with_all = true;
    /// Gauge pressure inside a closed cloth, Pa: a force p * (area vector) / 3 on each corner of
    /// each triangle, along its winding's normal (outward for a closed mesh wound counter-clockwise
    /// seen from outside), so a positive pressure inflates it (pillows, balloons).  0: none.
    double pressure_pa = 0.0;
    /// Whether this cloth takes part in cloth-cloth contact (with itself and the other cloths), when
    /// the simulator's cloth-cloth response is on.
    bool self_collision = true;
    /// This cloth's cloth-cloth contact distance, metres (at most the simulator's, which sets the
    /// detection margins); negative: the simulator's.  A pair of cloths keeps the mean of the two.
    double self_contact_distance_m = -1.0;
    std::vector<double> pin_weights;  ///< one per pinned entry, in [0, 1]; empty: all exact (1)
    double pin_stiffness_n_m = 100.0;  ///< goal spring of a soft pin at weight 1 (k = w * this), N/m
    VecX membrane_scale, bending_scale, mass_scale, rest_length_scale;  ///< #V each, or empty
    /// Seams (issue 15): vertex pairs (local indices) to be sewn, each pulled together by a
    /// zero-length spring of seam_stiffness_n_m inside the implicit step (SeamSprings).
    std::vector<std::array<Index, 2>> seam_pairs;
    double seam_stiffness_n_m = 20.0;
    /// A welded garment's rest shape (muslin.seams): #F*3 x 3, triangle f's rest corners in rows
    /// 3f..3f+2 (each triangle keeps its own flat pattern triangle where the sewn panels cannot be
    /// laid out flat together); empty: the triangles of `rest`.
    MatX3 triangle_rest;
    /// Bending measures against a flat rest shape (no rest curvature) with its stencils built on
    /// `rest`: a garment sewn from flat panels, whose `rest` is the sewn placement.
    bool flat_bending_rest = false;
    /// Warp direction of an orthotropic material (see warp_directions): one 3-D direction (1 row)
    /// or one per triangle, or texture coordinates per vertex / per triangle corner; neither: the
    /// default (+X projected into each triangle).
    MatX3 warp_direction;
    MatX2 uv;
};

/// A soft pin: a goal spring of `stiffness` (N/m) from `vertex` (global) to pin `pin`'s target.
struct SoftPin {
    Index vertex = -1;
    Index pin = -1;  ///< index into SceneModel::pinned() (and so into the pin targets)
    double stiffness = 0.0;
};

/// Static description of every cloth in a scene, concatenated in the given order (warp.sim's
/// Model): topology, rest shape, lumped masses, materials, pins and the energies built on them.
/// Vertex i of cloth c is global vertex offset(c) + i, so user order is preserved.
class SceneModel final {
public:
    /// Validates everything and throws std::invalid_argument with a message naming the cloth.
    explicit SceneModel(const std::vector<ClothDesc>& cloths);
    SceneModel(const SceneModel&) = delete;
    SceneModel& operator=(const SceneModel&) = delete;

    Index num_vertices() const { return m_topology->num_vertices(); }
    Index num_cloths() const { return static_cast<Index>(m_offsets.size()) - 1; }
    Index offset(Index cloth) const { return m_offsets[check_cloth(cloth)]; }
    Index num_cloth_vertices(Index cloth) const { return m_offsets[check_cloth(cloth) + 1] - m_offsets[cloth]; }
    const std::string& name(Index cloth) const { return m_names[check_cloth(cloth)]; }
    /// `cloth` if it names a cloth of this scene, else throws std::out_of_range saying the range.
    Index check_cloth(Index cloth) const {
        if (cloth < 0 || cloth >= num_cloths())
            throw std::out_of_range("cloth index " + std::to_string(cloth) + " out of range: the scene has " +
                                    std::to_string(num_cloths()) + " cloths (0 to " + std::to_string(num_cloths() - 1) + ")");
        return cloth;
    }
    /// Friction between global vertex i's cloth and a collider of friction mu_collider: the
    /// geometric mean sqrt(mu_cloth mu_collider) when the cloth has a friction of its own (so either
    /// side at 0 makes the contact frictionless), else mu_collider.
    double friction_with(Index vertex, double mu_collider) const {
        const double mu_cloth = m_cloth_friction[m_cloth_of_vertex[vertex]];
        return mu_cloth < 0.0 ? mu_collider : std::sqrt(mu_cloth * mu_collider);
    }
    /// Friction between two cloths in contact (cloth-cloth response; the same cloth twice for self
    /// contact): the geometric mean sqrt(mu_a mu_b) of their own frictions, a cloth without one
    /// counting as 0, so a pair is frictionless (as before issue 14) unless both cloths have one.
    double friction_between(Index cloth_a, Index cloth_b) const {
        const double mu_a = std::max(0.0, m_cloth_friction[cloth_a]), mu_b = std::max(0.0, m_cloth_friction[cloth_b]);
        return cloth_a == cloth_b ? mu_a : std::sqrt(mu_a * mu_b);
    }
    /// Whether any cloth-cloth pair can have friction (some cloth has a positive friction of its own).
    bool has_cloth_friction() const {
        return std::any_of(m_cloth_friction.begin(), m_cloth_friction.end(), [](double mu) { return mu > 0.0; });
    }

    const Topology& topology() const { return *m_topology; }
    const MatX3& rest() const { return m_rest; }
    /// Where the cloths start (each cloth's positions, or its rest shape where none were given).
    const MatX3& initial_positions() const { return m_initial; }
    const VecX& vertex_mass() const { return m_vertex_mass; }  ///< kg, lumped (A rho / 3 per corner)
    const VecX& vertex_area() const { return m_vertex_area; }  ///< m^2, lumped (A / 3 per corner)
    const std::vector<Material>& materials() const { return m_materials; }  ///< one per cloth
    const std::vector<Index>& triangle_material() const { return m_triangle_material; }
    /// Global indices of pinned vertices, cloth by cloth in each cloth's given order.
    const std::vector<Index>& pinned() const { return m_pinned; }
    Index num_pins_of(Index cloth) const { return m_pin_offsets[check_cloth(cloth) + 1] - m_pin_offsets[cloth]; }
    Index pin_offset(Index cloth) const { return m_pin_offsets[check_cloth(cloth)]; }
    /// Weight of each pin (same order as pinned()): 1 exact, below 1 a soft pin or none (0).
    const std::vector<double>& pin_weights() const { return m_pin_weight; }
    bool is_exact_pin(size_t pin) const { return m_pin_weight[pin] == 1.0; }
    /// The soft pins (weight in (0, 1)), in pin order.
    const std::vector<SoftPin>& soft_pins() const { return m_soft_pins; }
    /// 1 for free vertices (soft-pinned ones included), 0 for exactly pinned ones (the CG filter).
    const std::vector<char>& free_mask() const { return m_free_mask; }
    Index cloth_of_vertex(Index vertex) const { return m_cloth_of_vertex[vertex]; }
    bool self_collides(Index cloth) const { return m_self_collides[cloth] != 0; }
    /// This cloth's own cloth-cloth contact distance (ClothDesc::self_contact_distance_m), negative
    /// where it has none (the simulator's applies).
    double self_contact_distance(Index cloth) const { return m_self_distance[check_cloth(cloth)]; }
    bool every_cloth_self_collides() const {
        return std::all_of(m_self_collides.begin(), m_self_collides.end(), [](char a) { return a != 0; });
    }
    /// Each cloth's gauge pressure, Pa (ClothDesc::pressure_pa).
    double pressure(Index cloth) const { return m_pressure[check_cloth(cloth)]; }
    bool has_pressure() const {
        return std::any_of(m_pressure.begin(), m_pressure.end(), [](double p) { return p != 0.0; });
    }
    /// Collision collections: whether global vertex `vertex`'s cloth collides with collider `collider`.
    bool vertex_sees_collider(Index vertex, Index collider) const {
        const Index c = m_cloth_of_vertex[vertex];
        if (m_cloth_sees_all[c]) return true;
        const auto& seen = m_cloth_colliders[c];
        return std::binary_search(seen.begin(), seen.end(), collider);
    }
    bool every_cloth_sees_every_collider() const {
        return std::all_of(m_cloth_sees_all.begin(), m_cloth_sees_all.end(), [](char a) { return a != 0; });
    }
    /// Throws std::invalid_argument, naming the cloth, if a collision collection names a collider
    /// index outside [0, num_colliders).
    void check_collider_indices(Index num_colliders) const;
    /// Per-vertex rest-length scale (1 where none was given): the strain limit's rest edges use the
    /// mean of their two ends' values.
    const VecX& rest_length_scale() const { return m_rest_length_scale; }

    const MembraneEnergy& membrane() const { return *m_membrane; }
    const BendingEnergy& bending() const { return *m_bending; }
    /// The open seams' springs (global vertex indices), all cloths together.
    const SeamSprings& seams() const { return m_seams; }

private:
    std::vector<Index> m_offsets, m_pin_offsets;
    std::vector<std::string> m_names;
    std::vector<double> m_cloth_friction;
    std::vector<Index> m_cloth_of_vertex;
    std::vector<std::vector<Index>> m_cloth_colliders;  ///< sorted, per cloth
    std::vector<char> m_cloth_sees_all;
    std::vector<double> m_pressure;
    std::vector<char> m_self_collides;
    std::vector<double> m_self_distance;
    std::unique_ptr<Topology> m_topology;
    MatX3 m_rest, m_initial;
    VecX m_vertex_mass, m_vertex_area;
    std::vector<Material> m_materials;
    std::vector<Index> m_triangle_material;
    std::vector<Index> m_pinned;
    std::vector<double> m_pin_weight;
    std::vector<SoftPin> m_soft_pins;
    std::vector<char> m_free_mask;
    VecX m_rest_length_scale;
    std::unique_ptr<MembraneEnergy> m_membrane;
    std::unique_ptr<BendingEnergy> m_bending;
    SeamSprings m_seams;
};

}  // namespace muslin
