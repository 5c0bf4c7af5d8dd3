#include "muslin/collision/untangle/untangler.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

#include "muslin/collision/narrow_phase/proximity.hpp"
#include "muslin/collision/untangle/triangle_intersection.hpp"

namespace muslin {

namespace {

Vec3 row(ConstRefX3 x, Index i) { return x.row(i).transpose(); }

struct UnionFind {
    std::vector<Index> parent;
    explicit UnionFind(Index n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
    Index root(Index i) {
        while (parent[i] != i) i = parent[i] = parent[parent[i]];
        return i;
    }
    void join(Index a, Index b) {
        a = root(a);
        b = root(b);
        if (a != b) parent[std::max(a, b)] = std::min(a, b);  // smallest index wins: order-independent
    }
};

}  // namespace

/// The moves proposed in one pass; per vertex the largest one wins (ties: the first proposed).
struct Untangler::Proposal {
    std::vector<Vec3> move;
    std::vector<double> length2;
    const std::vector<char>* fixed;
    Proposal(Index n, const std::vector<char>& fixed_mask) : move(n, Vec3::Zero()), length2(n, 0.0), fixed(&fixed_mask) {}
    void propose(Index v, const Vec3& d) {
        if ((*fixed)[v] || !d.allFinite()) return;
        const double l2 = d.squaredNorm();
        if (l2 > length2[v]) {
            length2[v] = l2;
            move[v] = d;
        }
    }
};

Untangler::Untangler(ConstRefX3 rest_vertices, const MatX3i& triangles, const std::vector<UntangleObstacle>& obstacles,
                     const std::vector<Index>& fixed, const UntangleSettings& settings)
    : m_settings(settings),
      m_num_vertices(static_cast<Index>(rest_vertices.rows())),
      m_triangles(triangles),
      m_primitives(triangles),
      m_finder(rest_vertices, triangles, obstacles) {
    if (settings.max_iterations < 0) throw std::invalid_argument("max_iterations must be >= 0");
    if (!(settings.gap_m >= 0.0) || !std::isfinite(settings.gap_m)) throw std::invalid_argument("gap_m must be >= 0");
    if (settings.threads < 1) throw std::invalid_argument("threads must be >= 1");
    if (settings.relax_iterations < 0) throw std::invalid_argument("relax_iterations must be >= 0");
    if (!(settings.strain_tolerance >= 0.0)) throw std::invalid_argument("strain_tolerance must be >= 0");
    if (rest_vertices.rows() < 1 || triangles.rows() < 1) throw std::invalid_argument("untangle: the cloth is empty");
    if (triangles.size() > 0 && (triangles.minCoeff() < 0 || triangles.maxCoeff() >= rest_vertices.rows()))
        throw std::invalid_argument("untangle: triangle indices out of range");
    m_fixed.assign(m_num_vertices, 0);
    for (Index v : fixed) {
        if (v < 0 || v >= m_num_vertices)
            throw std::invalid_argument("pinned vertex " + std::to_string(v) + " is out of range [0, " +
                                        std::to_string(m_num_vertices) + ")");
        m_fixed[v] = 1;
    }
    // Obstacles: unit face normals, flipped as a whole when the mesh's signed volume is negative (a
    // closed mesh modelled inside out); open meshes keep their own orientation.
    for (const auto& o : obstacles) {
        const Index nf = static_cast<Index>(o.triangles.rows());
        MatX3 normals(nf, 3);
        double volume = 0.0;
        for (Index f = 0; f < nf; ++f) {
            const Vec3 a = row(o.vertices, o.triangles(f, 0)), b = row(o.vertices, o.triangles(f, 1)),
                       c = row(o.vertices, o.triangles(f, 2));
            volume += a.dot(b.cross(c));
            const Vec3 n = (b - a).cross(c - a);
            const double len = n.norm();
            normals.row(f) = (len > 0.0 ? Vec3(n / len) : Vec3::Zero()).transpose();
        }
        if (volume < 0.0) normals = -normals;
        m_obstacle_normals.push_back(normals);
        const Vec3 lo = o.vertices.colwise().minCoeff().transpose(), hi = o.vertices.colwise().maxCoeff().transpose();
        m_obstacle_size.push_back((hi - lo).norm());
    }
    for (const auto& e : m_primitives.edges())
        m_rest_length.push_back((row(rest_vertices, e[0]) - row(rest_vertices, e[1])).norm());
    // Vertex -> (neighbour, edge) lists, CSR, for the region flood fill.
    const auto& edges = m_primitives.edges();
    m_neighbour_offsets.assign(m_num_vertices + 1, 0);
    for (const auto& e : edges) {
        ++m_neighbour_offsets[e[0] + 1];
        ++m_neighbour_offsets[e[1] + 1];
    }
    std::partial_sum(m_neighbour_offsets.begin(), m_neighbour_offsets.end(), m_neighbour_offsets.begin());
    m_neighbour_vertex.resize(2 * edges.size());
    m_neighbour_edge.resize(2 * edges.size());
    std::vector<Index> fill(m_neighbour_offsets.begin(), m_neighbour_offsets.end() - 1);
    for (Index e = 0; e < static_cast<Index>(edges.size()); ++e) {
        for (int s = 0; s < 2; ++s) {
            const Index at = fill[edges[e][s]]++;
            m_neighbour_vertex[at] = edges[e][1 - s];
            m_neighbour_edge[at] = e;
        }
    }
}

Index Untangler::edge_id(Index a, Index b) const {
    const std::array<Index, 2> key{std::min(a, b), std::max(a, b)};
    const auto& edges = m_primitives.edges();
    const auto it = std::lower_bound(edges.begin(), edges.end(), key);
    return (it != edges.end() && *it == key) ? static_cast<Index>(it - edges.begin()) : -1;
}

bool Untangler::closest_on_obstacle(Index obstacle, const Vec3& p, double radius_hint, Vec3& closest,
                                    Index& triangle) const {
    const UntangleObstacle& o = m_finder.obstacles()[obstacle];
    const Bvh& bvh = m_finder.obstacle_bvh(obstacle);
    const double limit = 2.0 * (m_obstacle_size[obstacle] + (p - row(o.vertices, 0)).norm());
    const auto lengths = Bvh::Volume::axis_lengths();
    // Grow a query box around p until it holds a triangle within its radius: every triangle closer
    // than r overlaps the box, so the nearest one found then is the nearest of all.
    for (double r = std::max(radius_hint, 1e-6); r <= 2.0 * limit; r *= 2.0) {
        Bvh::Volume box;
        box.extend(p);
        std::array<double, Bvh::Volume::num_axes> amount;
        for (int i = 0; i < Bvh::Volume::num_axes; ++i) amount[i] = r * lengths[i];
        box.inflate(amount);
        double best = r;
        triangle = -1;
        bvh.for_each_overlap(box, [&](Index f) {
            const Vec3 a = row(o.vertices, o.triangles(f, 0)), b = row(o.vertices, o.triangles(f, 1)),
                       c = row(o.vertices, o.triangles(f, 2));
            const PointTriangleProximity prox = point_triangle_proximity(p, a, b, c);
            if (prox.distance < best || (prox.distance == best && triangle >= 0 && f < triangle)) {
                best = prox.distance;
                triangle = f;
                closest = prox.weights[0] * a + prox.weights[1] * b + prox.weights[2] * c;
            }
        });
        if (triangle >= 0) return true;
    }
    return false;
}

bool Untangler::resolve_pass(const Intersections& found, MatX3& x) const {
    const Index n = m_num_vertices;
    const double gap = m_settings.gap_m;
    const auto& edges = m_primitives.edges();
    const Index ne = static_cast<Index>(edges.size());
    const auto& obstacles = m_finder.obstacles();

    // Cut every cloth edge that crosses a surface, and label the pieces left (flood fill over the
    // uncut edges, in vertex order so labels do not depend on anything but the input).
    std::vector<char> cut(ne, 0);
    for (const auto& c : found.crossings)
        if (c.cloth_edge) {
            const Index e = edge_id(c.v0, c.v1);
            if (e >= 0) cut[e] = 1;
        }
    std::vector<Index> region(n, -1), region_size;
    std::vector<Index> queue;
    queue.reserve(n);
    for (Index s = 0; s < n; ++s) {
        if (region[s] >= 0) continue;
        const Index label = static_cast<Index>(region_size.size());
        region[s] = label;
        queue.assign(1, s);
        for (size_t k = 0; k < queue.size(); ++k) {
            const Index v = queue[k];
            for (Index j = m_neighbour_offsets[v]; j < m_neighbour_offsets[v + 1]; ++j) {
                const Index w = m_neighbour_vertex[j];
                if (cut[m_neighbour_edge[j]] || region[w] >= 0) continue;
                region[w] = label;
                queue.push_back(w);
            }
        }
        region_size.push_back(static_cast<Index>(queue.size()));
    }
    const Index num_regions = static_cast<Index>(region_size.size());

    Proposal proposal(n, m_fixed);
    auto tri_corner = [&](Index f, int k) { return row(x, m_triangles(f, k)); };

    // --- obstacles -------------------------------------------------------------------------------
    std::vector<Index> inside_votes(num_regions, 0), outside_votes(num_regions, 0), region_obstacle(num_regions, -1);
    for (const auto& c : found.crossings) {
        if (c.collider < 0) continue;
        const UntangleObstacle& o = obstacles[c.collider];
        const auto& normals = m_obstacle_normals[c.collider];
        if (c.cloth_edge) {
            // A cloth edge through an obstacle face: its end behind the face is inside.
            const Vec3 nrm = normals.row(c.triangle).transpose();
            const Vec3 a = row(o.vertices, o.triangles(c.triangle, 0));
            const double d0 = nrm.dot(row(x, c.v0) - a), d1 = nrm.dot(row(x, c.v1) - a);
            const Index behind = d0 < d1 ? c.v0 : c.v1, front = d0 < d1 ? c.v1 : c.v0;
            const double depth = std::min(d0, d1);
            if (region[behind] != region[front]) {
                ++inside_votes[region[behind]];
                ++outside_votes[region[front]];
                if (region_obstacle[region[behind]] < 0) region_obstacle[region[behind]] = c.collider;
            } else {
                proposal.propose(behind, (gap - depth) * nrm);
            }
        } else {
            // An obstacle edge through a cloth triangle: move the triangle off it, along the face
            // normal of the obstacle triangle owning the edge, until the edge is behind it.
            const Index face = c.edge_triangle;
            const Vec3 nrm = normals.row(face).transpose();
            const Index f = c.triangle;
            const Vec3 a = tri_corner(f, 0), b = tri_corner(f, 1), cc = tri_corner(f, 2);
            Vec3 m = (b - a).cross(cc - a);
            if (!(m.norm() > 0.0)) continue;
            m.normalize();
            if (m.dot(nrm) < 0.0) m = -m;
            const double poke = std::max(m.dot(row(o.vertices, c.v0) - a), m.dot(row(o.vertices, c.v1) - a));
            const double along = (poke + gap) / std::max(m.dot(nrm), 0.3);
            for (int k = 0; k < 3; ++k) proposal.propose(m_triangles(f, k), along * nrm);
        }
    }
    std::vector<char> inside(num_regions, 0);
    for (Index r = 0; r < num_regions; ++r) inside[r] = inside_votes[r] > outside_votes[r];
    for (Index v = 0; v < n; ++v) {
        const Index r = region[v];
        if (!inside[r]) continue;
        const Index ob = region_obstacle[r];
        Vec3 closest;
        Index face;
        const Vec3 p = row(x, v);
        if (!closest_on_obstacle(ob, p, 2.0 * gap, closest, face)) continue;
        const Vec3 nrm = m_obstacle_normals[ob].row(face).transpose();
        const Vec3 off = p - closest;
        const double dist = off.norm();
        if (off.dot(nrm) > 0.0) {  // this vertex of the region is already in front
            if (dist < gap) proposal.propose(v, (gap - dist) * (off / dist));
            continue;
        }
        const Vec3 out = dist > 1e-12 ? Vec3(-off / dist) : nrm;
        proposal.propose(v, closest + gap * out - p);
    }

    // --- self intersections ----------------------------------------------------------------------
    // Contours: self pairs chained by shared triangles.
    const Index np = static_cast<Index>(found.pairs.size());
    UnionFind contours(np);
    std::vector<Index> first_pair_of(m_triangles.rows(), -1);
    for (Index i = 0; i < np; ++i) {
        const auto& p = found.pairs[i];
        if (p.collider >= 0) continue;
        for (Index f : {p.cloth, p.other}) {
            if (first_pair_of[f] < 0) first_pair_of[f] = i;
            else contours.join(i, first_pair_of[f]);
        }
    }
    std::vector<std::vector<Index>> contour_crossings(np);
    for (Index k = 0; k < static_cast<Index>(found.crossings.size()); ++k) {
        const auto& c = found.crossings[k];
        if (c.collider < 0 && c.pair >= 0) contour_crossings[contours.root(c.pair)].push_back(k);
    }
    struct Seed {
        Index vertex;
        Vec3 origin, normal;
    };
    std::vector<std::vector<Seed>> seeds(num_regions);
    std::vector<Vec3> gradient(n, Vec3::Zero());
    std::vector<Index> ring_of(n, -1);
    std::vector<signed char> side_of(m_triangles.rows(), -1), side_seen(n, -1);
    std::vector<Index> side_seen_list;
    std::vector<Index> touched;
    for (Index root = 0; root < np; ++root) {
        const auto& list = contour_crossings[root];
        if (list.empty()) continue;
        // Valid seeds of region R: crossings with exactly one end in R through a triangle outside R.
        auto seeds_of = [&](Index R, std::vector<Seed>* out) {
            Index count = 0;
            for (Index k : list) {
                const auto& c = found.crossings[k];
                const bool in0 = region[c.v0] == R, in1 = region[c.v1] == R;
                if (in0 == in1) continue;
                bool triangle_in_R = false;
                for (int j = 0; j < 3; ++j) triangle_in_R |= region[m_triangles(c.triangle, j)] == R;
                if (triangle_in_R) continue;
                ++count;
                if (!out) continue;
                const Vec3 a = tri_corner(c.triangle, 0), b = tri_corner(c.triangle, 1), cc = tri_corner(c.triangle, 2);
                Vec3 nrm = (b - a).cross(cc - a);
                if (!(nrm.norm() > 0.0)) continue;
                nrm.normalize();
                const Index inner = in0 ? c.v0 : c.v1, outer = in0 ? c.v1 : c.v0;
                if (nrm.dot(row(x, outer) - a) < 0.0) nrm = -nrm;  // towards the side the region goes back to
                out->push_back({inner, a, nrm});
            }
            return count;
        };
        Index chosen = -1;
        for (Index k : list) {
            const auto& c = found.crossings[k];
            if (region[c.v0] == region[c.v1]) continue;
            for (Index R : {region[c.v0], region[c.v1]}) {
                if (chosen >= 0 && (region_size[R] > region_size[chosen] ||
                                    (region_size[R] == region_size[chosen] && R >= chosen)))
                    continue;
                if (seeds_of(R, nullptr) > 0) chosen = R;
            }
        }
        if (chosen >= 0) {
            seeds_of(chosen, &seeds[chosen]);
            continue;
        }
        // Nothing to flood: shrink the contour along the gradient of its length (Volino and
        // Magnenat-Thalmann 2006), the largest vertex move as deep as the deepest crossing.
        double depth = 0.0;
        touched.clear();
        for (Index k : list) {
            const auto& c = found.crossings[k];
            const Vec3 a = tri_corner(c.triangle, 0), b = tri_corner(c.triangle, 1), cc = tri_corner(c.triangle, 2);
            Vec3 nrm = (b - a).cross(cc - a);
            if (nrm.norm() > 0.0) nrm.normalize();
            depth = std::max(depth, std::min(std::abs(nrm.dot(row(x, c.v0) - a)), std::abs(nrm.dot(row(x, c.v1) - a))));
        }
        std::vector<Index> pair_list;
        for (Index k : list) pair_list.push_back(found.crossings[k].pair);
        pair_list.erase(std::unique(pair_list.begin(), pair_list.end()), pair_list.end());
        for (Index i : pair_list) {
            const auto& p = found.pairs[i];
            const std::array<Vec3, 3> t0{tri_corner(p.cloth, 0), tri_corner(p.cloth, 1), tri_corner(p.cloth, 2)};
            const std::array<Vec3, 3> t1{tri_corner(p.other, 0), tri_corner(p.other, 1), tri_corner(p.other, 2)};
            double length;
            std::array<Vec3, 6> g;
            if (!contour_segment_gradient(t0, t1, length, g)) continue;
            for (int k = 0; k < 6; ++k) {
                const Index v = m_triangles(k < 3 ? p.cloth : p.other, k % 3);
                if (gradient[v].isZero(0.0)) touched.push_back(v);
                gradient[v] += g[k];
            }
        }
        // One direction for the whole contour where its triangles split into two sides (each pair's
        // two triangles on opposite sides): the relative translation of the sides that shortens
        // the contour most, side 0 moving against it and side 1 along (Volino and
        // Magnenat-Thalmann 2006, sec. 3.2: a consistent correction per contour).
        bool consistent = true;
        for (Index i : pair_list) side_of[found.pairs[i].cloth] = side_of[found.pairs[i].other] = -1;
        side_of[found.pairs[pair_list.front()].cloth] = 0;
        for (bool changed = true; changed && consistent;) {
            changed = false;
            for (Index i : pair_list) {
                const Index f = found.pairs[i].cloth, g = found.pairs[i].other;
                if (side_of[f] >= 0 && side_of[g] < 0) { side_of[g] = 1 - side_of[f]; changed = true; }
                else if (side_of[g] >= 0 && side_of[f] < 0) { side_of[f] = 1 - side_of[g]; changed = true; }
                else if (side_of[f] >= 0 && side_of[f] == side_of[g]) consistent = false;
            }
        }
        Vec3 relative = Vec3::Zero();
        if (consistent) {
            for (Index i : pair_list)
                for (Index f : {found.pairs[i].cloth, found.pairs[i].other}) {
                    if (side_of[f] < 0) consistent = false;
                    for (int k = 0; k < 3; ++k) {
                        const Index v = m_triangles(f, k);
                        if (side_seen[v] >= 0 && side_seen[v] != side_of[f]) consistent = false;
                        side_seen[v] = side_of[f];
                    }
                }
            for (Index v : touched)
                if (side_seen[v] == 0) relative += gradient[v];
            for (Index i : pair_list)
                for (Index f : {found.pairs[i].cloth, found.pairs[i].other})
                    for (int k = 0; k < 3; ++k) side_seen_list.push_back(m_triangles(f, k));
        }
        double largest = 0.0;
        if (consistent && relative.norm() > 0.0) {
            const Vec3 unit = relative.normalized();
            for (Index v : touched) gradient[v] = side_seen[v] == 0 ? Vec3(-unit) : unit;
            largest = 1.0;
        } else {
            for (Index v : touched) largest = std::max(largest, gradient[v].norm());
        }
        for (Index v : side_seen_list) side_seen[v] = -1;
        side_seen_list.clear();
        if (largest > 0.0) {
            // The move fades out over kIcmRings rings of neighbours, so the contour's vertices do not
            // leave the cloth around them behind (each ring takes the mean move of its inner
            // neighbours, scaled down linearly).
            constexpr int kIcmRings = 3;
            std::vector<Index> ring(touched.begin(), touched.end()), next;
            for (Index v : ring) {
                gradient[v] *= (consistent && relative.norm() > 0.0 ? 1.0 : -1.0) * (depth + gap) / largest;
                proposal.propose(v, gradient[v]);
                ring_of[v] = 0;
            }
            std::vector<Index> all(ring);
            for (int r = 1; r <= kIcmRings; ++r) {
                next.clear();
                for (Index v : ring)
                    for (Index j = m_neighbour_offsets[v]; j < m_neighbour_offsets[v + 1]; ++j) {
                        const Index w = m_neighbour_vertex[j];
                        if (ring_of[w] >= 0) continue;
                        ring_of[w] = r;
                        next.push_back(w);
                    }
                const double fade = 1.0 - static_cast<double>(r) / (kIcmRings + 1);
                for (Index w : next) {
                    Vec3 mean = Vec3::Zero();
                    int inner = 0;
                    for (Index j = m_neighbour_offsets[w]; j < m_neighbour_offsets[w + 1]; ++j) {
                        const Index u = m_neighbour_vertex[j];
                        if (ring_of[u] == r - 1) {
                            mean += gradient[u];
                            ++inner;
                        }
                    }
                    gradient[w] = fade / (1.0 - static_cast<double>(r - 1) / (kIcmRings + 1)) * mean / inner;
                    proposal.propose(w, gradient[w]);
                }
                all.insert(all.end(), next.begin(), next.end());
                ring.swap(next);
            }
            for (Index v : all) {
                gradient[v].setZero();
                ring_of[v] = -1;
            }
        }
        for (Index v : touched) gradient[v].setZero();
    }
    // Regions passing back: each vertex takes the plane of its nearest seed (breadth-first over the
    // region's edges) and goes gap beyond it, if it is not there yet.
    std::vector<Index> plane_of(n, -1);
    for (Index R = 0; R < num_regions; ++R) {
        const auto& list = seeds[R];
        if (list.empty() || inside[R]) continue;
        queue.clear();
        for (Index s = 0; s < static_cast<Index>(list.size()); ++s)
            if (plane_of[list[s].vertex] < 0) {
                plane_of[list[s].vertex] = s;
                queue.push_back(list[s].vertex);
            }
        for (size_t k = 0; k < queue.size(); ++k) {
            const Index v = queue[k];
            for (Index j = m_neighbour_offsets[v]; j < m_neighbour_offsets[v + 1]; ++j) {
                const Index w = m_neighbour_vertex[j];
                if (cut[m_neighbour_edge[j]] || plane_of[w] >= 0 || region[w] != R) continue;
                plane_of[w] = plane_of[v];
                queue.push_back(w);
            }
        }
        for (Index v : queue) {
            const Seed& s = list[plane_of[v]];
            const double d = s.normal.dot(row(x, v) - s.origin);
            if (d < gap) proposal.propose(v, (gap - d) * s.normal);
        }
    }

    bool moved = false;
    for (Index v = 0; v < n; ++v)
        if (proposal.length2[v] > 0.0) {
            x.row(v) += proposal.move[v].transpose();
            moved = true;
        }
    return moved;
}

void Untangler::keep_gap(MatX3& x) const {
    const double gap = m_settings.gap_m;
    if (!(gap > 0.0)) return;
    const Index n = m_num_vertices;
    const Index num_obstacles = static_cast<Index>(m_finder.obstacles().size());
    // Each vertex reads only itself, so the loop is parallel and its result order-free.
    parallel_for(n, Parallelism{m_settings.threads}, [&](Index begin, Index end) {
        for (Index v = begin; v < end; ++v) {
            if (m_fixed[v]) continue;
            for (Index ob = 0; ob < num_obstacles; ++ob) {
                const Vec3 p = row(x, v);
                const UntangleObstacle& o = m_finder.obstacles()[ob];
                const Bvh& bvh = m_finder.obstacle_bvh(ob);
                Bvh::Volume box;
                box.extend(p);
                const auto lengths = Bvh::Volume::axis_lengths();
                std::array<double, Bvh::Volume::num_axes> amount;
                for (int i = 0; i < Bvh::Volume::num_axes; ++i) amount[i] = gap * lengths[i];
                box.inflate(amount);
                double best = gap;
                Index face = -1;
                Vec3 closest = p;
                bvh.for_each_overlap(box, [&](Index f) {
                    const Vec3 a = row(o.vertices, o.triangles(f, 0)), b = row(o.vertices, o.triangles(f, 1)),
                               c = row(o.vertices, o.triangles(f, 2));
                    const PointTriangleProximity prox = point_triangle_proximity(p, a, b, c);
                    if (prox.distance < best) {
                        best = prox.distance;
                        face = f;
                        closest = prox.weights[0] * a + prox.weights[1] * b + prox.weights[2] * c;
                    }
                });
                if (face < 0) continue;
                const Vec3 off = p - closest;
                const Vec3 nrm = m_obstacle_normals[ob].row(face).transpose();
                if (off.dot(nrm) < 0.0) continue;  // behind a face: not this pass's business
                const Vec3 out = best > 1e-12 ? Vec3(off / best) : nrm;
                x.row(v) = (closest + gap * out).transpose();
            }
        }
    }, 128);
}

int Untangler::relax(const MatX3& start, MatX3& x) {
    const auto& edges = m_primitives.edges();
    const Index ne = static_cast<Index>(edges.size());
    const double tol = m_settings.strain_tolerance;
    // Only edges the untangling made worse than they were (and than tol) are relaxed: strain the
    // input had is the user's, not ours to remove.
    std::vector<double> allowed(ne);
    for (Index e = 0; e < ne; ++e) {
        const double l = (row(start, edges[e][0]) - row(start, edges[e][1])).norm();
        allowed[e] = std::max(tol, m_rest_length[e] > 0.0 ? std::abs(l / m_rest_length[e] - 1.0) : 0.0);
    }
    std::vector<Vec3> sum(m_num_vertices);
    std::vector<Index> count(m_num_vertices);
    // One Jacobi pass: each over-strained edge proposes moving its ends towards its rest length;
    // a vertex takes half the mean of its edges' proposals.  Returns false when no edge needs it.
    auto jacobi_pass = [&]() {
        std::fill(sum.begin(), sum.end(), Vec3::Zero());
        std::fill(count.begin(), count.end(), 0);
        bool any = false;
        for (Index e = 0; e < ne; ++e) {
            const Index i = edges[e][0], j = edges[e][1];
            const Vec3 d = row(x, j) - row(x, i);
            const double l = d.norm(), L = m_rest_length[e];
            if (!(l > 0.0) || !(L > 0.0) || std::abs(l / L - 1.0) <= allowed[e]) continue;
            const int movable = !m_fixed[i] + !m_fixed[j];
            if (movable == 0) continue;
            const Vec3 fix = (l - L) / l * d / movable;  // each movable end takes its share
            if (!m_fixed[i]) { sum[i] += fix; ++count[i]; }
            if (!m_fixed[j]) { sum[j] -= fix; ++count[j]; }
            any = true;
        }
        for (Index v = 0; v < m_num_vertices; ++v)
            if (count[v] > 0) x.row(v) += (0.5 * sum[v] / count[v]).transpose();
        return any;
    };
    // Passes run in blocks between intersection checks (a check costs far more than a pass).  A
    // block that makes the cloth cross anything is undone where it did -- the triangles of the new
    // pairs go back -- and entirely if that is not enough; then the relaxation goes on one pass per
    // check, and ends at the first single pass undone entirely.
    int block_size = 5;
    int passes = 0;
    while (passes < m_settings.relax_iterations) {
        const MatX3 before = x;
        const int passes_before = passes;
        bool any = true;
        const int block = std::min(block_size, m_settings.relax_iterations - passes);
        for (int k = 0; k < block && any; ++k) {
            any = jacobi_pass();
            passes += any;
        }
        Intersections found = find(x);
        if (!found.empty()) {
            for (const auto& p : found.pairs) {
                for (int k = 0; k < 3; ++k) x.row(m_triangles(p.cloth, k)) = before.row(m_triangles(p.cloth, k));
                if (p.collider < 0)
                    for (int k = 0; k < 3; ++k) x.row(m_triangles(p.other, k)) = before.row(m_triangles(p.other, k));
            }
            if (!find(x).empty()) {
                x = before;
                passes = passes_before;
                if (block == 1) break;
                block_size = 1;
                continue;
            }
        }
        if (!any) break;
    }
    return passes;
}

UntangleResult Untangler::untangle(ConstRefX3 x_in) {
    const auto start = std::chrono::steady_clock::now();
    if (x_in.rows() != m_num_vertices)
        throw std::invalid_argument("untangle: vertices must be a " + std::to_string(m_num_vertices) + " x 3 array");
    if (!x_in.allFinite()) throw std::invalid_argument("untangle: vertices must be finite");
    UntangleResult result;
    result.vertices = x_in;
    result.before = find(result.vertices);
    result.after = result.before;
    while (!result.after.empty() && result.iterations < m_settings.max_iterations) {
        ++result.iterations;
        if (!resolve_pass(result.after, result.vertices)) break;
        result.after = find(result.vertices);
    }
    result.converged = result.after.empty();
    if (result.converged && result.iterations > 0) result.relax_passes = relax(MatX3(x_in), result.vertices);
    if (result.converged && result.iterations > 0) {
        // Leave the obstacles' contact distance to the ordinary collision handling, but start it off
        // the surface; keep the push only if it crossed nothing.
        MatX3 pushed = result.vertices;
        keep_gap(pushed);
        if (find(pushed).empty()) {
            result.vertices = pushed;
            result.gap_kept = true;
        }
    }
    result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return result;
}

}  // namespace muslin
