#include "muslin/mesh/topology.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <tuple>

namespace muslin {

namespace {

std::string tri_str(const MatX3i& t, Index f) {
    return "(" + std::to_string(t(f, 0)) + ", " + std::to_string(t(f, 1)) + ", " + std::to_string(t(f, 2)) + ")";
}

}  // namespace

Topology::Topology(Index num_vertices, const MatX3i& triangles) : m_num_vertices(num_vertices), m_triangles(triangles) {
    if (num_vertices <= 0 || triangles.rows() == 0)
        throw std::invalid_argument("empty mesh: a cloth needs at least 3 vertices and 1 triangle (got " +
                                    std::to_string(num_vertices) + " vertices, " + std::to_string(triangles.rows()) +
                                    " triangles)");
    const Index nf = num_triangles();
    std::vector<char> used(num_vertices, 0);
    for (Index f = 0; f < nf; ++f) {
        for (int k = 0; k < 3; ++k) {
            const Index v = triangles(f, k);
            if (v < 0 || v >= num_vertices)
                throw std::invalid_argument("triangle " + std::to_string(f) + " " + tri_str(triangles, f) +
                                            " has vertex index " + std::to_string(v) + " out of range [0, " +
                                            std::to_string(num_vertices) + "): fix the triangle indices");
            used[v] = 1;
        }
        if (triangles(f, 0) == triangles(f, 1) || triangles(f, 1) == triangles(f, 2) || triangles(f, 0) == triangles(f, 2))
            throw std::invalid_argument("triangle " + std::to_string(f) + " " + tri_str(triangles, f) +
                                        " repeats a vertex (degenerate): remove it");
    }
    for (Index v = 0; v < num_vertices; ++v)
        if (!used[v])
            throw std::invalid_argument("vertex " + std::to_string(v) +
                                        " belongs to no triangle (a loose vertex has no mass): remove unreferenced vertices");

    // Duplicate triangles: same vertex set in any order.
    std::vector<std::tuple<Index, Index, Index, Index>> sorted_tris(nf);
    for (Index f = 0; f < nf; ++f) {
        std::array<Index, 3> s{triangles(f, 0), triangles(f, 1), triangles(f, 2)};
        std::sort(s.begin(), s.end());
        sorted_tris[f] = {s[0], s[1], s[2], f};
    }
    std::sort(sorted_tris.begin(), sorted_tris.end());
    for (Index i = 1; i < nf; ++i) {
        const auto& a = sorted_tris[i - 1];
        const auto& b = sorted_tris[i];
        if (std::get<0>(a) == std::get<0>(b) && std::get<1>(a) == std::get<1>(b) && std::get<2>(a) == std::get<2>(b))
            throw std::invalid_argument("triangles " + std::to_string(std::get<3>(a)) + " and " +
                                        std::to_string(std::get<3>(b)) + " are duplicates " +
                                        tri_str(triangles, std::get<3>(b)) + ": remove one of them");
    }

    // Half-edges sorted by undirected key give edges, their faces and hinges.
    struct HalfEdge {
        Index a, b, face, opposite;
    };
    std::vector<HalfEdge> half(3 * static_cast<size_t>(nf));
    for (Index f = 0; f < nf; ++f)
        for (int k = 0; k < 3; ++k) {
            const Index u = triangles(f, k), w = triangles(f, (k + 1) % 3), o = triangles(f, (k + 2) % 3);
            half[3 * f + k] = {std::min(u, w), std::max(u, w), f, o};
        }
    std::sort(half.begin(), half.end(), [](const HalfEdge& x, const HalfEdge& y) {
        return std::tie(x.a, x.b, x.face) < std::tie(y.a, y.b, y.face);
    });
    for (size_t i = 0; i < half.size();) {
        size_t j = i;
        while (j < half.size() && half[j].a == half[i].a && half[j].b == half[i].b) ++j;
        m_edges.push_back({half[i].a, half[i].b});
        const size_t count = j - i;
        if (count == 1) ++m_num_boundary_edges;
        else if (count == 2) m_hinges.push_back(Hinge{{half[i].a, half[i].b, half[i].opposite, half[i + 1].opposite},
                                          {half[i].face, half[i + 1].face}});
        else ++m_num_nonmanifold_edges;
        i = j;
    }
}

}  // namespace muslin
