#pragma once
#include <array>
#include <vector>

#include "muslin/common/parallel.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

class SceneModel;

/// What one StrainLimiter::apply did.
struct StrainLimitStats {
    int iterations = 0;        ///< passes that moved something
    Index limited_edges = 0;   ///< edges beyond the limit before the first pass
    double worst_excess = 0.0; ///< before the first pass: the largest length / allowed length - 1
    Index tethered_vertices = 0;  ///< vertices pulled back towards their attachment
};

/// Strain limiting by iterated constraint projection on the mesh edges (Provot 1995; the velocity
/// form of Bridson, Fedkiw, Anderson 2002 sec. 6): after the implicit solve, an edge longer than
/// (1 + limit) times its rest length is shortened to that length, its two vertices moving along it
/// in inverse proportion to their masses (a pinned vertex does not move), and the velocities
/// follow the positions (v1 = (x1 - x0) / h).  Only stretch is limited, never compression.
///
/// Before the edge passes, long-range attachments (Kim, Chentanez, Mueller 2012) take the global
/// stretch a hanging cloth builds up, which edge passes alone remove only after hundreds of passes:
/// each free vertex is kept within (1 + limit) times its geodesic rest distance (shortest path
/// along rest edges, an upper bound of the true one) from its nearest pinned vertex.
///
/// The passes are Gauss-Seidel over a greedy edge colouring (no two edges of a colour share a
/// vertex): colour by colour, the edges of one colour are projected in parallel, so the result is
/// bit-identical for any thread count.  Passes run until no edge exceeds the limit by more than
/// `tolerance` (relative) or `max_iterations`.
///
/// Orthotropic materials (wovens, knits) are limited along their yarns instead of their edges:
/// each triangle's warp and weft stretch |F e_warp|, |F e_weft| (the material frame of
/// MembraneEnergy) is kept within 1 + limit by the same projection (a constraint on the triangle's
/// three vertices), and their edges are not limited.  Diagonal edges measure shear too, which
/// wovens drape with (G h ~ 20-100 N/m against E h ~ 2e3): an edge limit held a cotton ribbon's
/// folds with 30% diagonal strain and threw it off the floor (docs/materials.md).
///
/// Each edge is limited by its own cloth's material (Material::strain_limit, issue 12 item 3), and
/// each tether by its vertex's; materials without one of their own use `fallback_limit` (the
/// simulator's strain_limit), and `override_materials` makes the fallback apply to every edge.  A
/// limit of 0 leaves those edges unlimited.
class StrainLimiter final {
public:
    explicit StrainLimiter(const SceneModel& model);

    StrainLimitStats apply(const MatX3& x0, MatX3& x1, MatX3& v1, double h, double fallback_limit,
                           bool override_materials, int max_iterations, const Parallelism& par,
                           double tolerance = 1e-3) const;
    /// Largest strain of the limited edges and yarns at positions x (length / rest length - 1).
    double max_strain(const MatX3& x) const;
    /// Whether any edge has a positive limit with these settings (else apply does nothing).
    bool active(double fallback_limit, bool override_materials) const;

private:
    void compute_attachments(const SceneModel& model, const std::vector<std::array<Index, 2>>& edges);

    std::vector<std::array<Index, 2>> m_edges;
    std::vector<double> m_rest_length;
    std::vector<double> m_inverse_mass;  ///< 0 for pinned vertices
    std::vector<double> m_edge_own_limit;    ///< per edge (colour order): its material's limit, negative: none
    std::vector<char> m_edge_limited;        ///< per edge (colour order): 0 for edges of orthotropic cloths
    /// Yarn constraints: per orthotropic triangle (colour order) its vertices, the shape-function
    /// gradients' warp (k = 0) and weft (k = 1) components, and its material's own limit.
    struct Fibre {
        std::array<Index, 3> v;
        std::array<double, 3> c[2];
        double own_limit;
    };
    std::vector<Fibre> m_fibres;
    std::vector<Index> m_fibre_colour_begin;
    std::vector<double> m_vertex_own_limit;  ///< per vertex: its material's limit, negative: none
    /// Edges (and rest lengths) grouped by colour: colour c is [m_colour_begin[c], m_colour_begin[c + 1]).
    std::vector<Index> m_colour_begin;
    /// Per vertex: its nearest pinned vertex by rest geodesic distance (-1: none reachable, or pinned).
    std::vector<Index> m_attachment;
    std::vector<double> m_attachment_distance;
};

}  // namespace muslin
