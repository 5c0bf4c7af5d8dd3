#pragma once
#include <array>
#include <vector>

#include "muslin/common/types.hpp"

namespace muslin {

/// Bending stencil around an interior edge: v[0], v[1] span the shared edge, v[2] is opposite in
/// the first triangle, v[3] opposite in the second.
struct Hinge {
    std::array<Index, 4> v;
    std::array<Index, 2> faces;  ///< the triangles holding v[2] and v[3]
};

/// Connectivity of a triangle mesh, built once and immutable.  Kept apart from geometry.
/// Throws std::invalid_argument (with the fix in the message) for empty meshes, out-of-range or
/// repeated indices, duplicate triangles and vertices used by no triangle.
class Topology final {
public:
    Topology(Index num_vertices, const MatX3i& triangles);

    Index num_vertices() const { return m_num_vertices; }
    Index num_triangles() const { return static_cast<Index>(m_triangles.rows()); }
    const MatX3i& triangles() const { return m_triangles; }
    /// Unique undirected edges (a < b).
    const std::vector<std::array<Index, 2>>& edges() const { return m_edges; }
    /// One hinge per edge shared by exactly two triangles (non-manifold edges get none).
    const std::vector<Hinge>& hinges() const { return m_hinges; }
    /// Edges with a single adjacent triangle.
    Index num_boundary_edges() const { return m_num_boundary_edges; }
    Index num_nonmanifold_edges() const { return m_num_nonmanifold_edges; }

private:
    Index m_num_vertices;
    MatX3i m_triangles;
    std::vector<std::array<Index, 2>> m_edges;
    std::vector<Hinge> m_hinges;
    Index m_num_boundary_edges = 0;
    Index m_num_nonmanifold_edges = 0;
};

}  // namespace muslin
