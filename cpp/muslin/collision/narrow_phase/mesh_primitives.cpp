#include "muslin/collision/narrow_phase/mesh_primitives.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace muslin {

MeshPrimitives::MeshPrimitives(const MatX3i& triangles) : m_triangles(triangles) {
    const Index nf = static_cast<Index>(triangles.rows());
    // The incidence tables below are indexed by vertex id: a negative one writes out of bounds.
    for (Index f = 0; f < nf; ++f)
        for (int k = 0; k < 3; ++k)
            if (triangles(f, k) < 0)
                throw std::invalid_argument("MeshPrimitives: triangle " + std::to_string(f) + " refers to vertex " +
                                            std::to_string(triangles(f, k)) + ": vertex indices must be 0-based and non-negative");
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
    // Incidence in CSR form, triangles ascending (filled in triangle order).
    const Index nv = nf ? triangles.maxCoeff() + 1 : 0;
    auto build = [nf](Index n, auto&& items_of, std::vector<Index>& offsets, std::vector<Index>& values) {
        offsets.assign(n + 1, 0);
        for (Index f = 0; f < nf; ++f)
            for (int k = 0; k < 3; ++k) ++offsets[items_of(f, k) + 1];
        for (Index i = 0; i < n; ++i) offsets[i + 1] += offsets[i];
        values.resize(offsets[n]);
        std::vector<Index> fill(offsets.begin(), offsets.end() - 1);
        for (Index f = 0; f < nf; ++f)
            for (int k = 0; k < 3; ++k) values[fill[items_of(f, k)]++] = f;
    };
    build(nv, [&](Index f, int k) { return triangles(f, k); }, m_vertex_offsets, m_vertex_triangles);
    build(static_cast<Index>(m_edges.size()), [&](Index f, int k) { return m_triangle_edges[f][k]; }, m_edge_offsets,
          m_edge_triangles);
    m_first_features.assign(nf, 0);
    for (Index f = 0; f < nf; ++f)
        for (int k = 0; k < 3; ++k) {
            if (*triangles_of_vertex(triangles(f, k)).first == f) m_first_features[f] |= first_corner(k);
            if (*triangles_of_edge(m_triangle_edges[f][k]).first == f) m_first_features[f] |= first_edge(k);
        }
    auto first_of = [&](std::pair<const Index*, const Index*> range) {
        FirstTriangle first;  // a vertex no triangle uses keeps -1s
        if (range.first != range.second) {
            first.triangle = *range.first;
            first.corners = {triangles(first.triangle, 0), triangles(first.triangle, 1), triangles(first.triangle, 2)};
        }
        return first;
    };
    m_first_of_vertex.resize(nv);
    for (Index v = 0; v < nv; ++v) m_first_of_vertex[v] = first_of(triangles_of_vertex(v));
    m_first_of_edge.resize(m_edges.size());
    for (size_t e = 0; e < m_edges.size(); ++e) m_first_of_edge[e] = first_of(triangles_of_edge(static_cast<Index>(e)));
}

}  // namespace muslin
