#include "muslin/collision/narrow_phase/closest_feature.hpp"

#include <algorithm>

#include "muslin/collision/narrow_phase/proximity.hpp"

namespace muslin {

bool is_closest_feature(const MeshPrimitives& primitives, ConstRefX3 x, Index f, const Vec3& weights, const Vec3& p,
                        double distance) {
    int zeros = 0, zero = -1, nonzero = -1;
    for (int c = 0; c < 3; ++c) {
        if (weights[c] == 0.0) {
            ++zeros;
            zero = c;
        } else {
            nonzero = c;
        }
    }
    if (zeros == 0) return true;
    const MatX3i& t = primitives.triangles();
    // Edge k of a triangle joins its corners k and k + 1, so the edge without corner `zero` is zero + 1.
    const auto [begin, end] = zeros == 1 ? primitives.triangles_of_edge(primitives.triangle_edges(f)[(zero + 1) % 3])
                                         : primitives.triangles_of_vertex(t(f, nonzero));
    // Rounding may put a neighbour sharing the very same closest point a hair closer; such a tie is
    // one point, kept through either triangle.
    const double tie = 1e-9 * distance + 1e-15;
    for (const Index* g = begin; g != end; ++g) {
        if (*g == f) continue;
        const auto row = [&](int c) { return Vec3(x.row(t(*g, c)).transpose()); };
        if (point_triangle_proximity(p, row(0), row(1), row(2)).distance < distance - tie) return false;
    }
    return true;
}

namespace {
constexpr double kSameNormal = 0.97, kDistinctNormal = 0.87;

double distinctness(const Vec3& n, const Vec3& kept) {
    return std::clamp((kSameNormal - n.dot(kept)) / (kSameNormal - kDistinctNormal), 0.0, 1.0);
}
}  // namespace

void weigh_by_distinct_normals(const std::vector<Vec3>& normals, std::vector<double>& weights) {
    weights.assign(normals.size(), 0.0);
    for (size_t j = 0; j < normals.size(); ++j) {
        double w = 1.0;
        for (size_t i = 0; i < j && w > 0.0; ++i)
            if (weights[i] > 0.0) w = std::min(w, distinctness(normals[j], normals[i]));
        weights[j] = w;
    }
}

}  // namespace muslin
