#pragma once
#include <array>
#include <vector>

#include "muslin/common/types.hpp"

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

private:
    MatX3i m_triangles;
    std::vector<std::array<Index, 2>> m_edges;
    std::vector<std::array<Index, 3>> m_triangle_edges;
};

}  // namespace muslin
