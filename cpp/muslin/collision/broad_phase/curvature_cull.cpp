// Self-collision culling by curvature: normal cones refitted with the tree and the contour
// condition that makes the cull exact (Volino & Magnenat-Thalmann 1994; Provot 1997).
#include "muslin/collision/broad_phase/curvature_cull.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <numeric>
#include <utility>

#include "muslin/collision/narrow_phase/proximity.hpp"

namespace muslin {

namespace {

struct Point2 {
    double u, w;
};

double cross2(const Point2& a, const Point2& b) { return a.u * b.w - a.w * b.u; }
double dot2(const Point2& a, const Point2& b) { return a.u * b.u + a.w * b.w; }
Point2 minus(const Point2& a, const Point2& b) { return {a.u - b.u, a.w - b.w}; }

double point_segment_distance(const Point2& p, const Point2& a, const Point2& b) {
    const Point2 ab = minus(b, a), ap = minus(p, a);
    const double len2 = dot2(ab, ab);
    const double t = len2 > 0.0 ? std::clamp(dot2(ap, ab) / len2, 0.0, 1.0) : 0.0;
    const Point2 d{ap.u - t * ab.u, ap.w - t * ab.w};
    return std::sqrt(dot2(d, d));
}

// Distance between segments ab and cd in the plane (0 if they cross).
double segment_distance(const Point2& a, const Point2& b, const Point2& c, const Point2& d) {
    const double o1 = cross2(minus(b, a), minus(c, a)), o2 = cross2(minus(b, a), minus(d, a));
    const double o3 = cross2(minus(d, c), minus(a, c)), o4 = cross2(minus(d, c), minus(b, c));
    if (((o1 > 0.0 && o2 < 0.0) || (o1 < 0.0 && o2 > 0.0)) && ((o3 > 0.0 && o4 < 0.0) || (o3 < 0.0 && o4 > 0.0)))
        return 0.0;
    return std::min({point_segment_distance(a, c, d), point_segment_distance(b, c, d), point_segment_distance(c, a, b),
                     point_segment_distance(d, a, b)});
}

// Two contour segments meeting at b (from a and to c) fold onto each other only where the
// directions a - b and c - b coincide: cross = 0 with dot > 0.  Both are quadratics in t over a
// linear step; in the Bernstein basis, all coefficients of dot negative or all of cross of one
// strict sign rule that out on the whole step.
bool corner_may_fold(const Point2& a0, const Point2& b0, const Point2& c0, const Point2& a1, const Point2& b1,
                     const Point2& c1) {
    const Point2 u0 = minus(a0, b0), w0 = minus(c0, b0), u1 = minus(a1, b1), w1 = minus(c1, b1);
    const double d0 = dot2(u0, w0), d1 = 0.5 * (dot2(u0, w1) + dot2(u1, w0)), d2 = dot2(u1, w1);
    if (d0 < 0.0 && d1 < 0.0 && d2 < 0.0) return false;
    const double c0c = cross2(u0, w0), c1c = 0.5 * (cross2(u0, w1) + cross2(u1, w0)), c2c = cross2(u1, w1);
    if ((c0c > 0.0 && c1c > 0.0 && c2c > 0.0) || (c0c < 0.0 && c1c < 0.0 && c2c < 0.0)) return false;
    return true;
}

struct SegmentBox {
    double lo_u, hi_u, lo_w, hi_w;
    Index segment;
};

struct ContourScratch {
    std::vector<Point2> p0, p1;
    std::vector<double> moved;
    std::vector<SegmentBox> boxes;
};

}  // namespace

CurvatureCull::CurvatureCull(const Bvh& bvh, const MeshPrimitives& primitives, ConstRefX3 rest)
    : m_bvh(bvh), m_rest(rest) {
    m_normals.resize(bvh.num_nodes());
    find_disks(primitives);
    refit(rest, rest);
}

void CurvatureCull::find_disks(const MeshPrimitives& primitives) {
    const Index num_nodes = m_bvh.num_nodes();
    const MatX3i& tris = primitives.triangles();
    const auto& edges = primitives.edges();
    std::vector<Index> faces, vertices, parent;
    std::vector<std::pair<Index, Index>> edge_faces, boundary;  // (edge, face), (vertex, neighbour)
    auto find = [&](Index i) {
        while (parent[i] != i) i = parent[i] = parent[parent[i]];
        return i;
    };
    m_contour_offsets.assign(1, 0);
    for (Index n = 0; n < num_nodes; ++n) {
        const auto& node = m_bvh.node(n);
        const auto close_node = [&] { m_contour_offsets.push_back(static_cast<Index>(m_contour_vertices.size())); };
        if (node.is_leaf()) {
            close_node();
            continue;
        }
        // A subtree is the preorder range [n, n + 2 leaves - 1).
        faces.clear();
        for (Index id = n; id < n + 2 * node.num_leaves - 1; ++id)
            if (m_bvh.node(id).is_leaf()) faces.push_back(m_bvh.node(id).triangle);
        const Index F = static_cast<Index>(faces.size());
        edge_faces.clear();
        vertices.clear();
        for (Index q = 0; q < F; ++q)
            for (int k = 0; k < 3; ++k) {
                edge_faces.push_back({primitives.triangle_edges(faces[q])[k], q});
                vertices.push_back(tris(faces[q], k));
            }
        std::sort(edge_faces.begin(), edge_faces.end());
        std::sort(vertices.begin(), vertices.end());
        const Index V = static_cast<Index>(std::unique(vertices.begin(), vertices.end()) - vertices.begin());
        parent.resize(F);
        std::iota(parent.begin(), parent.end(), Index{0});
        boundary.clear();
        Index E = 0;
        bool manifold = true;
        for (size_t i = 0; i < edge_faces.size() && manifold;) {
            size_t j = i;
            while (j < edge_faces.size() && edge_faces[j].first == edge_faces[i].first) ++j;
            ++E;
            if (j - i == 1) {
                const auto& e = edges[edge_faces[i].first];
                boundary.push_back({e[0], e[1]});
                boundary.push_back({e[1], e[0]});
            } else if (j - i == 2) {
                parent[find(edge_faces[i].second)] = find(edge_faces[i + 1].second);
            } else {
                manifold = false;
            }
            i = j;
        }
        bool disk = manifold && V - E + F == 1 && !boundary.empty() &&
                    static_cast<Index>(boundary.size()) / 2 <= kMaxContour;
        for (Index q = 0; q < F && disk; ++q) disk = find(q) == find(0);
        if (disk) {
            // One boundary loop through every boundary edge, each boundary vertex on exactly two.
            std::sort(boundary.begin(), boundary.end());
            for (size_t i = 0; i < boundary.size() && disk; i += 2)
                disk = i + 1 < boundary.size() && boundary[i + 1].first == boundary[i].first &&
                       (i + 2 >= boundary.size() || boundary[i + 2].first != boundary[i].first);
            const size_t start = m_contour_vertices.size();
            const Index first = boundary.front().first;
            Index previous = -1, current = first;
            const size_t loop_edges = boundary.size() / 2;
            while (disk) {
                m_contour_vertices.push_back(current);
                const auto it = std::lower_bound(boundary.begin(), boundary.end(), std::make_pair(current, Index{-1}));
                const Index next = it->second != previous ? it->second : (it + 1)->second;
                previous = current;
                current = next;
                if (current == first || m_contour_vertices.size() - start > loop_edges) break;
            }
            if (!disk || m_contour_vertices.size() - start != loop_edges) m_contour_vertices.resize(start);
        }
        close_node();
    }
    m_sorted_contours = m_contour_vertices;
    for (Index n = 0; n < num_nodes; ++n)
        std::sort(m_sorted_contours.begin() + m_contour_offsets[n], m_sorted_contours.begin() + m_contour_offsets[n + 1]);
}

void CurvatureCull::refit(ConstRefX3 x0, ConstRefX3 x1, const Parallelism& par) {
    const MatX3i& tris = m_bvh.triangles();
    auto unit = [](const Vec3& v, Vec3& out) {
        const double n = v.norm();
        if (!(n > 0.0)) return false;
        out = v / n;
        return true;
    };
    parallel_for(m_bvh.num_triangles(), par, [&](Index f0, Index f1) {
        for (Index f = f0; f < f1; ++f) {
            const Vec3 a0 = x0.row(tris(f, 0)).transpose(), b0 = x0.row(tris(f, 1)).transpose(), c0 = x0.row(tris(f, 2)).transpose();
            const Vec3 a1 = x1.row(tris(f, 0)).transpose(), b1 = x1.row(tris(f, 1)).transpose(), c1 = x1.row(tris(f, 2)).transpose();
            const Vec3 e0 = b0 - a0, g0 = c0 - a0, e1 = b1 - a1, g1 = c1 - a1;
            Vec3 n[3];
            NormalBox& box = m_normals[m_bvh.leaf_of(f)];
            // A degenerate triangle has no normal: its box is the whole cube, which no cone holds.
            if (!unit(e0.cross(g0), n[0]) || !unit(e1.cross(g1), n[1])) {
                box = {-1.0, -1.0, -1.0, 1.0, 1.0, 1.0};
                continue;
            }
            const int count = unit(e0.cross(g1) + e1.cross(g0), n[2]) ? 3 : 2;
            for (int k = 0; k < 3; ++k) box[k] = box[k + 3] = n[0][k];
            for (int q = 1; q < count; ++q)
                for (int k = 0; k < 3; ++k) {
                    box[k] = std::min(box[k], n[q][k]);
                    box[k + 3] = std::max(box[k + 3], n[q][k]);
                }
        }
    }, 1024);
    // Inner nodes from their children, in the hierarchy's bottom-up walk (subtrees on the team).
    m_bvh.for_each_node_bottom_up(par, [&](Index id) {
        const auto& node = m_bvh.node(id);
        if (node.is_leaf()) return;
        const NormalBox& l = m_normals[node.left];
        const NormalBox& r = m_normals[node.right];
        NormalBox& box = m_normals[id];
        for (int k = 0; k < 3; ++k) {
            box[k] = std::min(l[k], r[k]);
            box[k + 3] = std::max(l[k + 3], r[k + 3]);
        }
    });
    m_x0 = x0;
    m_x1 = x1;
    m_static = m_x0 == m_x1;
}

Vec3 CurvatureCull::axis(const NormalBox& b, double* cos_bound) {
    const Vec3 center(0.5 * (b[0] + b[3]), 0.5 * (b[1] + b[4]), 0.5 * (b[2] + b[5]));
    const double len = center.norm();
    if (!(len > 1e-12)) {
        *cos_bound = -1.0;
        return Vec3::Zero();
    }
    const Vec3 c = center / len;
    // Every unit normal lies in the box, the convex hull of its corners.  Within an angle below 90
    // degrees of c the points form a convex cone, so if every corner lies within it so does the
    // box: the smallest cosine between c and a corner bounds the normals' (exact for the corners,
    // where the box's c . p bound overstates the angle up to 1.4-fold off the coordinate axes).
    double bound = 1.0;
    for (int corner = 0; corner < 8; ++corner) {
        const Vec3 p(b[corner & 1 ? 3 : 0], b[corner & 2 ? 4 : 1], b[corner & 4 ? 5 : 2]);
        const double norm = p.norm();
        bound = std::min(bound, norm > 0.0 ? c.dot(p) / norm : -1.0);
    }
    *cos_bound = bound;  // <= 0: no cone of less than 90 degrees holds the box
    return c;
}

double CurvatureCull::cone_cos(Index node) const {
    double bound;
    axis(m_normals[node], &bound);
    return bound;
}

Index CurvatureCull::num_disk_nodes() const {
    Index count = 0;
    for (size_t n = 0; n + 1 < m_contour_offsets.size(); ++n) count += m_contour_offsets[n + 1] > m_contour_offsets[n];
    return count;
}

std::vector<Index> CurvatureCull::contour(Index node) const {
    return {m_contour_vertices.begin() + m_contour_offsets[node], m_contour_vertices.begin() + m_contour_offsets[node + 1]};
}

bool CurvatureCull::region_is_flat(Index node, double clearance, std::int64_t* work) const {
    const Index begin = m_contour_offsets[node], end = m_contour_offsets[node + 1];
    const Index m = end - begin;
    if (m < 3) return false;
    double cos_bound;
    const Vec3 c = axis(m_normals[node], &cos_bound);
    if (!(cos_bound >= kFlatCos)) return false;
    if (work) *work += kContourSegmentWork * m;
    return contour_stays_simple(m_contour_vertices.data() + begin, m, c, clearance);
}

PairCull CurvatureCull::union_verdict(Index a, Index b, double clearance, std::int64_t* work) const {
    const Index* loop_a = m_contour_vertices.data() + m_contour_offsets[a];
    const Index* loop_b = m_contour_vertices.data() + m_contour_offsets[b];
    const Index ma = m_contour_offsets[a + 1] - m_contour_offsets[a], mb = m_contour_offsets[b + 1] - m_contour_offsets[b];
    if (ma < 3 || mb < 3) return PairCull::test; // not disks; their descendants may be
    NormalBox box;
    for (int k = 0; k < 3; ++k) {
        box[k] = std::min(m_normals[a][k], m_normals[b][k]);
        box[k + 3] = std::max(m_normals[a][k + 3], m_normals[b][k + 3]);
    }
    double cos_bound;
    const Vec3 c = axis(box, &cos_bound);
    if (!(cos_bound >= kFlatCos)) return PairCull::test;
    // The shared vertices (on both loops: a vertex of both regions bounds both, their triangles
    // being disjoint).  Descendants share a subset of them.
    const Index* sorted_a = m_sorted_contours.data() + m_contour_offsets[a];
    const Index* sorted_b = m_sorted_contours.data() + m_contour_offsets[b];
    if (work) *work += kContourSegmentWork * (ma + mb) / 4;  // the intersection and arc checks below
    thread_local std::vector<Index> shared;
    shared.clear();
    std::set_intersection(sorted_a, sorted_a + ma, sorted_b, sorted_b + mb, std::back_inserter(shared));
    const Index k = static_cast<Index>(shared.size());
    if (k <= 1) return PairCull::test_below;
    // Glued along the whole of a loop, or too long a union loop to test: leave it to the children.
    if (k >= ma || k >= mb || ma + mb - 2 * k + 2 > kMaxContour) return PairCull::test;
    auto is_shared = [&](Index v) { return std::binary_search(shared.begin(), shared.end(), v); };
    // The shared vertices must be one run s_1 .. s_k of a's loop (starting at i0) ...
    Index i0 = -1;
    for (Index i = 0; i < ma && i0 < 0; ++i)
        if (is_shared(loop_a[i]) && !is_shared(loop_a[i == 0 ? ma - 1 : i - 1])) i0 = i;
    for (Index t = 0; t < k; ++t)
        if (!is_shared(loop_a[(i0 + t) % ma])) return PairCull::test;  // several arcs: not a disk
    // ... and the same run, in either direction, of b's: the arc's k - 1 edges bound both regions.
    const Index j0 = static_cast<Index>(std::find(loop_b, loop_b + mb, loop_a[i0]) - loop_b);
    if (j0 == mb) return PairCull::test;
    const Index step = loop_b[(j0 + 1) % mb] == loop_a[(i0 + 1) % ma] ? 1 : mb - 1;
    for (Index t = 1; t < k; ++t)
        if (loop_b[(j0 + t * step) % mb] != loop_a[(i0 + t) % ma]) return PairCull::test;
    // The union's loop: a's from s_k round to s_1, then b's from s_1 away from the arc to before s_k.
    thread_local std::vector<Index> loop;
    loop.clear();
    for (Index t = k - 1; t <= ma; ++t) loop.push_back(loop_a[(i0 + t) % ma]);
    for (Index t = 1; t <= mb - k; ++t) loop.push_back(loop_b[(j0 + (mb - t) * step) % mb]);
    if (work) *work += kContourSegmentWork * static_cast<std::int64_t>(loop.size());
    return contour_stays_simple(loop.data(), static_cast<Index>(loop.size()), c, clearance) ? PairCull::skip
                                                                                             : PairCull::test;
}

RegionCull CurvatureCull::culling(double clearance) const {
    return {[this, clearance](Index node, std::int64_t& work) { return region_is_flat(node, clearance, &work); },
            [this, clearance](Index a, Index b, std::int64_t& work) { return union_verdict(a, b, clearance, &work); }};
}

bool CurvatureCull::contour_stays_simple(const Index* loop, Index m, const Vec3& c, double clearance) const {
    // Projection onto the plane normal to c.
    int smallest = 0;
    for (int k = 1; k < 3; ++k)
        if (std::abs(c[k]) < std::abs(c[smallest])) smallest = k;
    const Vec3 u = c.cross(Vec3::Unit(smallest)).normalized(), w = c.cross(u);
    // Per-thread scratch: the traversal asks this for thousands of small loops per pass.
    thread_local ContourScratch scratch;
    std::vector<Point2>& p0 = scratch.p0;
    std::vector<Point2>& p1 = scratch.p1;
    std::vector<double>& moved = scratch.moved;
    std::vector<SegmentBox>& boxes = scratch.boxes;
    p0.resize(m);
    p1.resize(m);
    moved.resize(m);
    boxes.resize(m);
    Point2 lo{INFINITY, INFINITY}, hi{-INFINITY, -INFINITY};
    for (Index i = 0; i < m; ++i) {
        const Index v = loop[i];
        const Vec3 a = m_x0.row(v).transpose();
        p0[i] = {u.dot(a), w.dot(a)};
        lo = {std::min(lo.u, p0[i].u), std::min(lo.w, p0[i].w)};
        hi = {std::max(hi.u, p0[i].u), std::max(hi.w, p0[i].w)};
        if (m_static) {
            p1[i] = p0[i];
        } else {
            const Vec3 b = m_x1.row(v).transpose();
            p1[i] = {u.dot(b), w.dot(b)};
        }
    }
    // The sweep below runs along u: make u the loop's longer extent (a mirror image changes nothing
    // the tests read).
    if (hi.w - lo.w > hi.u - lo.u)
        for (Index i = 0; i < m; ++i) {
            std::swap(p0[i].u, p0[i].w);
            std::swap(p1[i].u, p1[i].w);
        }
    auto next = [m](Index i) { return i + 1 == m ? 0 : i + 1; };
    for (Index i = 0; i < m; ++i) {
        const Index j = next(i), k = next(j);
        if (corner_may_fold(p0[i], p0[j], p0[k], p1[i], p1[j], p1[k])) return false;
    }
    // Segments that share no vertex: the distance between two segments moves by at most the sum
    // of the largest displacements of their ends, and a common translation moves it not at all, so
    // over the step it stays above its start value less twice the largest displacement relative to
    // the loop's mean motion (the ribbon falling in its own plane keeps its contour's shape).
    double most = 0.0;
    if (m_static) {
        std::fill(moved.begin(), moved.end(), 0.0);
    } else {
        Point2 mean{0.0, 0.0};
        for (Index i = 0; i < m; ++i) {
            mean.u += (p1[i].u - p0[i].u) / static_cast<double>(m);
            mean.w += (p1[i].w - p0[i].w) / static_cast<double>(m);
        }
        for (Index i = 0; i < m; ++i) {
            const Point2 d{p1[i].u - p0[i].u - mean.u, p1[i].w - p0[i].w - mean.w};
            moved[i] = std::sqrt(dot2(d, d));
            most = std::max(most, moved[i]);
        }
    }
    // Segment i joins loop vertices i and i + 1; its box holds it at the start, grown by half the
    // clearance and the largest relative displacement.  Boxes are swept in order of their lower u.
    const double grow = 0.5 * clearance + most;
    for (Index i = 0; i < m; ++i) {
        const Index j = next(i);
        boxes[i] = {std::min(p0[i].u, p0[j].u) - grow, std::max(p0[i].u, p0[j].u) + grow,
                    std::min(p0[i].w, p0[j].w) - grow, std::max(p0[i].w, p0[j].w) + grow, i};
    }
    std::sort(boxes.begin(), boxes.end(), [](const SegmentBox& a, const SegmentBox& b) {
        return a.lo_u < b.lo_u || (a.lo_u == b.lo_u && a.segment < b.segment);
    });
    for (Index a = 0; a < m; ++a)
        for (Index b = a + 1; b < m && boxes[b].lo_u <= boxes[a].hi_u; ++b) {
            if (boxes[b].lo_w > boxes[a].hi_w || boxes[a].lo_w > boxes[b].hi_w) continue;
            const Index s = boxes[a].segment, t = boxes[b].segment;
            if (next(s) == t || next(t) == s) continue;  // neighbours: the corner test above
            const double drift = 2.0 * std::max({moved[s], moved[next(s)], moved[t], moved[next(t)]});
            const double distance = segment_distance(p0[s], p0[next(s)], p0[t], p0[next(t)]);
            if (distance <= drift) return false;  // they may cross over the step
            if (distance <= clearance + drift && !rest_neighbours(loop[s], loop[next(s)], loop[t], loop[next(t)], clearance))
                return false;
        }
    return true;
}

bool CurvatureCull::rest_neighbours(Index a, Index b, Index c, Index d, double clearance) const {
    auto p = [this](Index v) { return Vec3(m_rest.row(v).transpose()); };
    return edge_edge_proximity(p(a), p(b), p(c), p(d)).distance <= kRestNeighbour * clearance;
}

}  // namespace muslin
