#include "muslin/collision/mesh_primitives.hpp"

#include <algorithm>

namespace muslin {

MeshPrimitives::MeshPrimitives(const MatX3i& triangles) : m_triangles(triangles) {
    const Index nf = static_cast<Index>(triangles.rows());
    std::vector<std::array<Index, 2>> all;
    all.reserve(3 * static_cast<size_t>(nf));
    for (Index f = 0; f < nf; ++f)
        for (int k = 0; k < 3; ++k) {
            const Index a = triangles(f, k), b = triangles(f, (k + 1) % 3);
            all.push_back({std::min(a, b), std::max(a, b)});
        }
    m_edges = all;
    std::sort(m_edges.begin(), m_edges.end());
    m_edges.erase(std::unique(m_edges.begin(), m_edges.end()), m_edges.end());
    m_triangle_edges.resize(nf);
    for (Index f = 0; f < nf; ++f)
        for (int k = 0; k < 3; ++k)
            m_triangle_edges[f][k] = static_cast<Index>(
                std::lower_bound(m_edges.begin(), m_edges.end(), all[3 * static_cast<size_t>(f) + k]) - m_edges.begin());
}

}  // namespace muslin
