#pragma once
#include <vector>

#include "muslin/collision/narrow_phase/mesh_primitives.hpp"
#include "muslin/collision/untangle/intersection_finder.hpp"
#include "muslin/common/parallel.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

struct UntangleSettings {
    int max_iterations = 100;  ///< detect-and-move passes before giving up
    double gap_m = 1e-3;       ///< distance the moved cloth is put beyond the surface it passed back through
    bool self_collision = true;
    int threads = 1;
    /// After the cloth is clean: Jacobi passes pulling the edges the moves stretched or compressed
    /// beyond strain_tolerance back towards their rest lengths (each pass kept only where it crosses
    /// nothing), so the moved region rejoins the rest of the cloth smoothly.  0 turns it off.
    int relax_iterations = 50;
    double strain_tolerance = 0.05;
};

/// Outcome of Untangler::untangle.  converged: `after` is empty (no intersecting pair left).
struct UntangleResult {
    MatX3 vertices;
    Intersections before;
    Intersections after;
    int iterations = 0;
    bool converged = false;
    bool gap_kept = false;  ///< the final push of cloth vertices to gap_m off the obstacles was kept
    int relax_passes = 0;   ///< strain relaxation passes run after the cloth was clean
    double seconds = 0.0;
};

/// Moves a cloth that intersects itself or static obstacles until no triangle pair intersects.
///
/// Each pass finds the intersecting pairs and their edge-triangle crossings (the intersection
/// contour, Volino and Magnenat-Thalmann 2006), cuts the cloth's edges that cross a surface, and
/// labels the pieces left (connected components over uncut edges: the regions of Baraff, Witkin and
/// Kass 2003's global intersection analysis).  Then:
///  - obstacles: a region whose cut edges end behind the obstacle's (outward-oriented) faces is the
///    part inside; its vertices go to the closest surface point plus gap_m.  Crossings that cut
///    nothing apart move the one vertex or triangle involved to the front side.
///  - self: per contour (pairs chained by shared triangles) the smallest region it bounds passes back:
///    each vertex goes gap_m beyond the plane of the triangle its nearest cut edge crossed.  A contour
///    that separates nothing (a loop inside a few triangles) is shrunk instead along the gradient of
///    its length (intersection contour minimization).
/// Per vertex the largest proposed move is applied.  A clean input is returned unchanged (bit for
/// bit) after one detection.  Pinned (`fixed`) vertices never move.
class Untangler final {
public:
    /// rest_vertices: #V x 3 rest shape (edge rest lengths for the relaxation), triangles: #F x 3,
    /// obstacles: static meshes, fixed: vertex indices that must not move.
    Untangler(ConstRefX3 rest_vertices, const MatX3i& triangles, const std::vector<UntangleObstacle>& obstacles,
              const std::vector<Index>& fixed, const UntangleSettings& settings);

    UntangleResult untangle(ConstRefX3 x);

    /// Intersections of x, as untangle() sees them.
    Intersections find(ConstRefX3 x) { return m_finder.find(x, m_settings.self_collision, Parallelism{m_settings.threads}); }

private:
    struct Proposal;
    bool resolve_pass(const Intersections& found, MatX3& x) const;
    void keep_gap(MatX3& x) const;
    int relax(const MatX3& start, MatX3& x);
    Index edge_id(Index a, Index b) const;
    bool closest_on_obstacle(Index obstacle, const Vec3& p, double radius_hint, Vec3& closest, Index& triangle) const;

    UntangleSettings m_settings;
    Index m_num_vertices;
    MatX3i m_triangles;
    MeshPrimitives m_primitives;
    IntersectionFinder m_finder;
    std::vector<MatX3> m_obstacle_normals;  ///< unit face normals, outward (closed meshes re-oriented by volume)
    std::vector<double> m_obstacle_size;    ///< bounding-box diagonal
    std::vector<Index> m_neighbour_offsets, m_neighbour_vertex, m_neighbour_edge;
    std::vector<char> m_fixed;
    std::vector<double> m_rest_length;
};

}  // namespace muslin
