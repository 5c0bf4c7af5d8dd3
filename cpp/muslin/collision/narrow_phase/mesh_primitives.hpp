#pragma once
#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "muslin/common/types.hpp"
#include "muslin/mesh/adjacency.hpp"

namespace muslin {

/// The primitives the exact leaf tests work on, derived once from a triangle list: unique
/// undirected edges (a < b, sorted) and each triangle's three edge ids (edge k joins corners k and
/// k + 1).  Unlike Topology it accepts any triangle soup (colliders may be non-manifold).
class MeshPrimitives final {
public:
    explicit MeshPrimitives(const MatX3i& triangles);

    const MatX3i& triangles() const { return m_triangles; }
    const std::vector<std::array<Index, 2>>& edges() const { return m_edges; }
    const std::array<Index, 3>& triangle_edges(Index f) const { return m_triangle_edges[f]; }
    Index num_triangles() const { return static_cast<Index>(m_triangles.rows()); }

    /// Triangles holding vertex v / edge e, ascending (CSR ranges [begin, end)).
    std::pair<const Index*, const Index*> triangles_of_vertex(Index v) const {
        return {m_vertex_triangles.data() + m_vertex_offsets[v], m_vertex_triangles.data() + m_vertex_offsets[v + 1]};
    }
    std::pair<const Index*, const Index*> triangles_of_edge(Index e) const {
        return {m_edge_triangles.data() + m_edge_offsets[e], m_edge_triangles.data() + m_edge_offsets[e + 1]};
    }
    /// A vertex's or an edge's first triangle (the first of triangles_of_vertex / triangles_of_edge)
    /// with its corners, side by side: the self passes' ownership test asks for it at most leaf
    /// pairs, and one read replaces an offset, an incidence and a corner lookup.
    struct FirstTriangle {
        Index triangle = -1;
        std::array<Index, 3> corners{-1, -1, -1};
    };
    const FirstTriangle& first_triangle_of_vertex(Index v) const { return m_first_of_vertex[v]; }
    const FirstTriangle& first_triangle_of_edge(Index e) const { return m_first_of_edge[e]; }
    /// True if triangles f and g share no vertex.
    bool disjoint(Index f, Index g) const { return !triangles_share_vertex(m_triangles, f, g); }
    /// Which of triangle f's features list f first among their triangles: bit c (0-2) for corner c,
    /// bit 3 + k for edge k.  Between two meshes a feature pair is tested in its first triangles'
    /// pair only; one byte per triangle instead of six scattered incidence lookups per leaf pair.
    std::uint8_t first_features(Index f) const { return m_first_features[f]; }
    static constexpr std::uint8_t first_corner(int c) { return std::uint8_t(1u << c); }
    static constexpr std::uint8_t first_edge(int k) { return std::uint8_t(8u << k); }
    static constexpr std::uint8_t kFirstCorners = 0x07, kFirstEdges = kFirstCorners << 3;  // all three of each

private:
    MatX3i m_triangles;
    std::vector<std::array<Index, 2>> m_edges;
    std::vector<std::array<Index, 3>> m_triangle_edges;
    std::vector<Index> m_vertex_offsets, m_vertex_triangles, m_edge_offsets, m_edge_triangles;
    std::vector<std::uint8_t> m_first_features;
    std::vector<FirstTriangle> m_first_of_vertex, m_first_of_edge;
};

static_assert(MeshPrimitives::kFirstCorners ==
              (MeshPrimitives::first_corner(0) | MeshPrimitives::first_corner(1) | MeshPrimitives::first_corner(2)));
static_assert(MeshPrimitives::kFirstEdges ==
              (MeshPrimitives::first_edge(0) | MeshPrimitives::first_edge(1) | MeshPrimitives::first_edge(2)));

}  // namespace muslin
