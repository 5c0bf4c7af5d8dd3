// Cloth-cloth detection of the pairs the traversal never tests (the 2-ring pairs its adjacent-
// triangle culling skips, self_rest_close.cpp): every proximity and CCD pass tests them here.
#include <algorithm>

#include "muslin/collision/narrow_phase/ccd.hpp"
#include "muslin/collision/narrow_phase/ccd_filter.hpp"
#include "muslin/collision/narrow_phase/proximity.hpp"
#include "muslin/collision/response/self_response.hpp"

namespace muslin {

namespace {

/// Whether the boxes of two point sets are farther apart than `gap` along some axis, so that no two
/// of their points (nor any points of their convex hulls) are within `gap`.  The factor keeps the
/// cull conservative against the exact tests' own rounding.
template <int A, int B>
bool boxes_apart(const std::array<const Vec3*, A>& a, const std::array<const Vec3*, B>& b, double gap) {
    const double reach = gap * (1.0 + 1e-9);
    for (int axis = 0; axis < 3; ++axis) {
        double a_lo = (*a[0])[axis], a_hi = a_lo, b_lo = (*b[0])[axis], b_hi = b_lo;
        for (int k = 1; k < A; ++k) a_lo = std::min(a_lo, (*a[k])[axis]), a_hi = std::max(a_hi, (*a[k])[axis]);
        for (int k = 1; k < B; ++k) b_lo = std::min(b_lo, (*b[k])[axis]), b_hi = std::max(b_hi, (*b[k])[axis]);
        if (b_lo - a_hi > reach || a_lo - b_hi > reach) return true;
    }
    return false;
}

}  // namespace

void SelfContactResponse::test_culled_pairs(const MatX3& x0, const MatX3& x1, bool continuous, double thickness,
                                            const Parallelism& par, std::vector<Stencil>& out) {
    const auto& vt = continuous ? m_ccd_culled_vt : m_proximity_culled_vt;
    const auto& ee = continuous ? m_ccd_culled_ee : m_proximity_culled_ee;
    const MatX3i& tris = m_primitives.triangles();
    const auto& edges = m_primitives.edges();
    auto p0 = [&](Index i) { return Vec3(x0.row(i).transpose()); };
    auto p1 = [&](Index i) { return Vec3(x1.row(i).transpose()); };
    auto test_vt = [&](Index v, Index f, std::vector<Stencil>& found) {
        const Index a = tris(f, 0), b = tris(f, 1), c = tris(f, 2);
        const Vec3 v0 = p0(v), a0 = p0(a), b0 = p0(b), c0 = p0(c);
        if (continuous) {
            const Vec3 v1 = p1(v), a1 = p1(a), b1 = p1(b), c1 = p1(c);
            // The leaf tests' conservative filter first (it drops only pairs the exact test finds nothing for).
            if (!vertex_triangle_may_collide(v0, a0, b0, c0, v1, a1, b1, c1, thickness)) return;
            const auto r = vertex_triangle_ccd(v0, a0, b0, c0, v1, a1, b1, c1, thickness);
            if (!r) return;
            found.push_back({{v, a, b, c}, {1.0, -r->weights[0], -r->weights[1], -r->weights[2]}, r->normal, r->distance});
        } else {
            if (boxes_apart<1, 3>({&v0}, {&a0, &b0, &c0}, thickness)) return;
            const PointTriangleProximity r = point_triangle_proximity(v0, a0, b0, c0);
            if (!(r.distance <= thickness)) return;
            found.push_back({{v, a, b, c}, {1.0, -r.weights[0], -r.weights[1], -r.weights[2]}, r.normal, r.distance});
        }
        found.back().triangle = f;
    };
    auto test_ee = [&](Index ea, Index eb, std::vector<Stencil>& found) {
        const auto& a = edges[ea];
        const auto& b = edges[eb];
        const Vec3 a00 = p0(a[0]), a10 = p0(a[1]), b00 = p0(b[0]), b10 = p0(b[1]);
        double dist = 0.0, s = 0.0, u = 0.0;
        Vec3 n;
        if (continuous) {
            const Vec3 a01 = p1(a[0]), a11 = p1(a[1]), b01 = p1(b[0]), b11 = p1(b[1]);
            if (!edge_edge_may_collide(a00, a10, b00, b10, a01, a11, b01, b11, thickness)) return;
            const auto r = edge_edge_ccd(a00, a10, b00, b10, a01, a11, b01, b11, thickness);
            if (!r) return;
            dist = r->distance, s = r->weights[0], u = r->weights[1], n = r->normal;
        } else {
            if (boxes_apart<2, 2>({&a00, &a10}, {&b00, &b10}, thickness)) return;
            const EdgeEdgeProximity r = edge_edge_proximity(a00, a10, b00, b10);
            if (!(r.distance <= thickness)) return;
            dist = r.distance, s = r.weights[0], u = r.weights[1], n = r.normal;
        }
        found.push_back({{a[0], a[1], b[0], b[1]}, {1.0 - s, s, -(1.0 - u), -u}, n, dist});
    };
    // Fixed blocks of pairs, each into its own list, joined in block order: the vertex-triangle
    // pairs first, then the edge-edge ones, each in their fixed order, for any thread count.
    constexpr Index kBlock = 512;
    const Index num_vt = static_cast<Index>(vt.size()), num_ee = static_cast<Index>(ee.size());
    const Index vt_blocks = (num_vt + kBlock - 1) / kBlock, ee_blocks = (num_ee + kBlock - 1) / kBlock;
    m_culled_block_stencils.resize(static_cast<size_t>(vt_blocks + ee_blocks));
    parallel_for(vt_blocks + ee_blocks, par, [&](Index first, Index last) {
        for (Index block = first; block < last; ++block) {
            std::vector<Stencil>& found = m_culled_block_stencils[block];
            found.clear();
            if (block < vt_blocks) {
                for (Index k = block * kBlock; k < std::min(num_vt, (block + 1) * kBlock); ++k) test_vt(vt[k][0], vt[k][1], found);
            } else {
                const Index begin = (block - vt_blocks) * kBlock;
                for (Index k = begin; k < std::min(num_ee, begin + kBlock); ++k) test_ee(ee[k][0], ee[k][1], found);
            }
        }
    }, /*grain=*/2);
    for (const std::vector<Stencil>& found : m_culled_block_stencils) out.insert(out.end(), found.begin(), found.end());
}

}  // namespace muslin
