#include "muslin/model/bending.hpp"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace muslin {

namespace {

Mat3 skew(const Vec3& v) {
    Mat3 s;
    s << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
    return s;
}

/// Twice the area-weighted normal of the triangles `fan` around a vertex (their own winding).
Vec3 fan_normal(const MatX3& x, const MatX3i& T, const Index* fan_begin, const Index* fan_end) {
    Vec3 n = Vec3::Zero();
    for (const Index* f = fan_begin; f != fan_end; ++f) {
        const Vec3 x0 = x.row(T(*f, 0)), x1 = x.row(T(*f, 1)), x2 = x.row(T(*f, 2));
        n += (x1 - x0).cross(x2 - x0);
    }
    return n;
}

/// Generalized finite-difference second derivatives at a vertex from neighbour offsets u_j (rest
/// tangent plane, in units of the mean neighbour distance): for each of xx, xy, yy the weights c
/// with sum c_j (f(u_j) - f(0)) = d2f for every quadratic f.  sum c_j u_j = 0 is imposed exactly
/// (affine maps have no curvature); the quadratic moments are matched in least squares with a
/// small penalty on far neighbours' weights, which picks the smallest weights when the moments
/// are under-determined and keeps a strip one triangle wide (whose cross curvature nothing can
/// measure) well posed.  Returns m x 3 weights (columns xx, xy, yy).
Eigen::MatrixXd second_derivative_weights(const std::vector<Vec2>& u) {
    const int m = static_cast<int>(u.size());
    Eigen::MatrixXd Q(3, m), G(2, m);
    for (int j = 0; j < m; ++j) {
        Q(0, j) = u[j].x() * u[j].x();
        Q(1, j) = u[j].x() * u[j].y();
        Q(2, j) = u[j].y() * u[j].y();
        G.col(j) = u[j];
    }
    // Moments that single out f_xx, f_xy, f_yy: sum c (u_x^2, u_x u_y, u_y^2) = (2,0,0), (0,1,0), (0,0,2).
    Eigen::Matrix3d target = Eigen::Matrix3d::Zero();
    target(0, 0) = 2.0;
    target(1, 1) = 1.0;
    target(2, 2) = 2.0;
    Eigen::MatrixXd kkt = Eigen::MatrixXd::Zero(m + 2, m + 2);
    kkt.topLeftCorner(m, m) = Q.transpose() * Q;
    for (int j = 0; j < m; ++j) kkt(j, j) += 1e-8 * std::pow(u[j].squaredNorm(), 2);
    kkt.topRightCorner(m, 2) = G.transpose();
    kkt.bottomLeftCorner(2, m) = G;
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(m + 2, 3);
    rhs.topRows(m) = Q.transpose() * target;
    return kkt.fullPivLu().solve(rhs).topRows(m);
}

/// Whether offsets u determine a quadratic's second derivatives (the 5 x m moment matrix has full
/// rank, with margin): else the stencil grows to the 2-ring.
bool determines_quadratics(const std::vector<Vec2>& u) {
    if (u.size() < 5) return false;
    Eigen::MatrixXd A(5, u.size());
    for (size_t j = 0; j < u.size(); ++j) A.col(j) << u[j].x(), u[j].y(), u[j].x() * u[j].x(), u[j].x() * u[j].y(), u[j].y() * u[j].y();
    const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(A).singularValues();
    return sv[4] > 0.05 * sv[0];
}

}  // namespace

BendingEnergy::BendingEnergy(const Topology& topology, const MatX3& rest, const std::vector<Material>& materials,
                             const std::vector<Index>& triangle_material, const std::vector<double>& vertex_scale,
                             const std::vector<char>& flat_rest)
    : m_topology(topology) {
    const Index nv = topology.num_vertices(), nf = topology.num_triangles();
    const MatX3i& T = topology.triangles();

    // Triangles around each vertex (CRS), and each vertex's material.
    m_fan_begin.assign(nv + 1, 0);
    for (Index f = 0; f < nf; ++f)
        for (int k = 0; k < 3; ++k) ++m_fan_begin[T(f, k) + 1];
    for (Index v = 0; v < nv; ++v) m_fan_begin[v + 1] += m_fan_begin[v];
    m_fan_triangle.resize(m_fan_begin[nv]);
    m_row_material.assign(nv, 0);
    {
        std::vector<Index> fill(m_fan_begin.begin(), m_fan_begin.end() - 1);
        for (Index f = 0; f < nf; ++f)
            for (int k = 0; k < 3; ++k) {
                m_fan_triangle[fill[T(f, k)]++] = f;
                m_row_material[T(f, k)] = triangle_material.at(f);
            }
    }

    // Neighbours, boundary vertices (on an edge without exactly two triangles) and mixed Voronoi
    // areas (Meyer et al. 2003, fig. 4: circumcentric cells, halved triangles where obtuse).
    std::vector<std::vector<Index>> neighbours(nv);
    for (const auto& e : topology.edges()) {
        neighbours[e[0]].push_back(e[1]);
        neighbours[e[1]].push_back(e[0]);
    }
    std::vector<char> boundary(nv, 1);
    {
        // An interior vertex has as many hinges (two-triangle edges) around it as edges.
        std::vector<Index> hinges_at(nv, 0);
        for (const Hinge& h : topology.hinges()) {
            ++hinges_at[h.v[0]];
            ++hinges_at[h.v[1]];
        }
        for (Index v = 0; v < nv; ++v) boundary[v] = hinges_at[v] != static_cast<Index>(neighbours[v].size());
    }
    m_vertex_area.assign(nv, 0.0);
    for (Index f = 0; f < nf; ++f) {
        Vec3 p[3];
        for (int k = 0; k < 3; ++k) p[k] = rest.row(T(f, k));
        const double area = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).norm();
        double cot[3];
        bool obtuse_at[3];
        for (int k = 0; k < 3; ++k) {
            const Vec3 a = p[(k + 1) % 3] - p[k], b = p[(k + 2) % 3] - p[k];
            cot[k] = a.dot(b) / a.cross(b).norm();
            obtuse_at[k] = a.dot(b) < 0.0;
        }
        const bool obtuse = obtuse_at[0] || obtuse_at[1] || obtuse_at[2];
        for (int k = 0; k < 3; ++k) {
            if (obtuse) {
                m_vertex_area[T(f, k)] += obtuse_at[k] ? 0.5 * area : 0.25 * area;
            } else {
                const int j = (k + 1) % 3, l = (k + 2) % 3;
                m_vertex_area[T(f, k)] += ((p[j] - p[k]).squaredNorm() * cot[l] + (p[l] - p[k]).squaredNorm() * cot[j]) / 8.0;
            }
        }
    }

    // Rows: second-derivative weights over the 1-ring; where it cannot determine a quadratic, the
    // 1-ring and the fan's far corners; at boundary vertices (one-sided second derivatives need
    // two rows inward) and where that fails too, the 2-ring.
    m_row_begin.assign(1, 0);
    m_row_weight.resize(nv);
    m_curved.assign(nv, 0);
    m_rest_derivatives.assign(nv, {Vec3::Zero(), Vec3::Zero(), Vec3::Zero()});
    m_rest_normal.assign(nv, Vec3::Zero());
    for (Index i = 0; i < nv; ++i) {
        const Vec3 xi = rest.row(i);
        Vec3 n = fan_normal(rest, T, &m_fan_triangle[m_fan_begin[i]], &m_fan_triangle[m_fan_begin[i + 1]]);
        if (!(n.norm() > 0.0)) {  // normals that cancel (mixed winding): any one triangle's plane
            const Index f = m_fan_triangle[m_fan_begin[i]];
            n = (rest.row(T(f, 1)) - rest.row(T(f, 0))).cross(rest.row(T(f, 2)) - rest.row(T(f, 0))).transpose();
        }
        n.normalize();
        double spacing = 0.0;
        for (Index j : neighbours[i]) spacing += (rest.row(j).transpose() - xi).norm();
        spacing /= static_cast<double>(neighbours[i].size());
        const Vec3 t1 = n.unitOrthogonal(), t2 = n.cross(t1);
        auto offsets = [&](const std::vector<Index>& ring) {
            std::vector<Vec2> u;
            for (Index j : ring) {
                const Vec3 d = rest.row(j).transpose() - xi;
                u.emplace_back(d.dot(t1) / spacing, d.dot(t2) / spacing);
            }
            return u;
        };
        std::vector<Index> ring = neighbours[i];
        std::sort(ring.begin(), ring.end());
        std::vector<Vec2> u = offsets(ring);
        if (!boundary[i] && !determines_quadratics(u)) {
            // The fan's far corners: vertices across the fan triangles' outer edges (on a checker
            // grid's valence-4 vertex, the cell diagonals), which keeps the stencil one ring wide.
            for (Index k = m_fan_begin[i]; k < m_fan_begin[i + 1]; ++k) {
                const Index f = m_fan_triangle[k];
                int corner = 0;
                while (T(f, corner) != i) ++corner;
                const Index a = T(f, (corner + 1) % 3), b = T(f, (corner + 2) % 3);
                for (Index q = m_fan_begin[a]; q < m_fan_begin[a + 1]; ++q) {
                    const Index g = m_fan_triangle[q];
                    if (g == f) continue;
                    for (int c = 0; c < 3; ++c)
                        if (T(g, c) == b) ring.push_back(T(g, 3 - c - [&] { int ca = 0; while (T(g, ca) != a) ++ca; return ca; }()));
                }
            }
            std::sort(ring.begin(), ring.end());
            ring.erase(std::unique(ring.begin(), ring.end()), ring.end());
            ring.erase(std::remove(ring.begin(), ring.end(), i), ring.end());
            u = offsets(ring);
        }
        if (boundary[i] || !determines_quadratics(u)) {
            ring = neighbours[i];
            for (Index j : neighbours[i])
                for (Index k : neighbours[j]) ring.push_back(k);
            std::sort(ring.begin(), ring.end());
            ring.erase(std::unique(ring.begin(), ring.end()), ring.end());
            ring.erase(std::remove(ring.begin(), ring.end(), i), ring.end());
            u = offsets(ring);
        }
        const Eigen::MatrixXd c = second_derivative_weights(u) / (spacing * spacing);
        // x_ab(i) = sum_j c_j (x_j - x_i): the vertex itself first, then its neighbours in index order.
        std::array<Vec3, 3> b = {Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
        Vec3 diagonal = Vec3::Zero();
        for (size_t k = 0; k < ring.size(); ++k) {
            const Vec3 ck = c.row(static_cast<Index>(k)).transpose();
            diagonal -= ck;
            for (int ab = 0; ab < 3; ++ab) b[ab] += ck[ab] * (rest.row(ring[k]).transpose() - xi);
        }
        m_stencil_vertex.push_back(i);
        m_stencil_coefficient.push_back(diagonal);
        for (size_t k = 0; k < ring.size(); ++k) {
            m_stencil_vertex.push_back(ring[k]);
            m_stencil_coefficient.push_back(c.row(static_cast<Index>(k)).transpose());
        }
        m_row_begin.push_back(static_cast<Index>(m_stencil_vertex.size()));
        m_row_weight[i] = materials.at(m_row_material[i]).bending_stiffness_n_m * m_vertex_area[i] *
                          (vertex_scale.empty() ? 1.0 : vertex_scale[i]);

        // Rest curvature: round-off (~1e-16 / spacing) on flat rest shapes; below 1e-9 / spacing (a
        // radius beyond ~1e9 spacings) the row is treated as flat.
        const double curvature = std::max({b[0].norm(), b[1].norm(), b[2].norm()});
        const bool forced_flat = !flat_rest.empty() && flat_rest[i] != 0;
        if (!forced_flat && curvature > 1e-9 / spacing) {
            const Vec3 N = fan_normal(rest, T, &m_fan_triangle[m_fan_begin[i]], &m_fan_triangle[m_fan_begin[i + 1]]);
            double fan_area = 0.0;
            for (Index k = m_fan_begin[i]; k < m_fan_begin[i + 1]; ++k) {
                const Index f = m_fan_triangle[k];
                fan_area += (rest.row(T(f, 1)) - rest.row(T(f, 0))).cross(rest.row(T(f, 2)) - rest.row(T(f, 0))).norm();
            }
            if (!(N.norm() > 1e-3 * fan_area))
                throw std::invalid_argument("vertex " + std::to_string(i) +
                                            ": its triangles' normals cancel in the curved rest shape (inconsistent "
                                            "winding): orient all triangles the same way");
            m_curved[i] = 1;
            m_rest_derivatives[i] = b;
            m_rest_normal[i] = N.normalized();
        }
    }

    // Corner entries of each curved row's fan (every fan vertex is in the row's stencil).
    m_fan_entry.resize(m_fan_triangle.size());
    for (Index i = 0; i < nv; ++i) {
        if (!m_curved[i]) continue;
        for (Index k = m_fan_begin[i]; k < m_fan_begin[i + 1]; ++k)
            for (int c = 0; c < 3; ++c) {
                const Index v = T(m_fan_triangle[k], c);
                const auto begin = m_stencil_vertex.begin() + m_row_begin[i], end = m_stencil_vertex.begin() + m_row_begin[i + 1];
                m_fan_entry[k][c] = static_cast<Index>(std::find(begin, end, v) - m_stencil_vertex.begin());
            }
    }
}

std::vector<std::array<Index, 2>> BendingEnergy::coupled_pairs() const {
    std::vector<std::array<Index, 2>> pairs;
    for (Index i = 0; i < num_rows(); ++i)
        for (Index a = m_row_begin[i]; a < m_row_begin[i + 1]; ++a)
            for (Index c = a + 1; c < m_row_begin[i + 1]; ++c)
                pairs.push_back({std::min(m_stencil_vertex[a], m_stencil_vertex[c]),
                                 std::max(m_stencil_vertex[a], m_stencil_vertex[c])});
    std::sort(pairs.begin(), pairs.end());
    pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
    return pairs;
}

std::array<Vec3, 3> BendingEnergy::residual(const MatX3& x, Index i, Vec3* g) const {
    std::array<Vec3, 3> r = {Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
    for (Index k = m_row_begin[i]; k < m_row_begin[i + 1]; ++k) {
        const Vec3 xk = x.row(m_stencil_vertex[k]).transpose();
        for (int ab = 0; ab < 3; ++ab) r[ab] += m_stencil_coefficient[k][ab] * xk;
    }
    if (g) g->setZero();
    if (!m_curved[i]) return r;
    const auto& b = m_rest_derivatives[i];
    const Vec3 N = fan_normal(x, m_topology.triangles(), &m_fan_triangle[m_fan_begin[i]], &m_fan_triangle[m_fan_begin[i + 1]]);
    const double length = N.norm();
    const Vec3& nbar = m_rest_normal[i];
    const Vec3 n = length > 0.0 ? Vec3(N / length) : nbar;
    const double c = nbar.dot(n);
    if (!(length > 0.0) || c < -1.0 + 1e-9) {  // crumpled or turned over: no rotation defined
        for (int ab = 0; ab < 3; ++ab) r[ab] -= b[ab];
        return r;
    }
    // Minimal rotation nbar -> n (Rodrigues):  R v = c v + w x v + (w.v) w / (1 + c),  w = nbar x n.
    const Vec3 w = nbar.cross(n);
    const double s = 1.0 / (1.0 + c);
    Vec3 Dr = Vec3::Zero();
    for (int ab = 0; ab < 3; ++ab) {
        const double wb = w.dot(b[ab]);
        r[ab] -= c * b[ab] + w.cross(b[ab]) + s * wb * w;
        if (!g) continue;
        // D = d(R b)/dn; the force term needs sum_ab m_ab D_ab^T r_ab.
        const Mat3 D = b[ab] * nbar.transpose() - skew(b[ab]) * skew(nbar) +
                       s * (w * b[ab].cross(nbar).transpose() + wb * skew(nbar)) - s * s * wb * w * nbar.transpose();
        Dr += kMultiplicity[ab] * (D.transpose() * r[ab]);
    }
    if (g) *g = (Dr - n * n.dot(Dr)) / length;  // through dn/dN = (I - n n^T) / |N|
    return r;
}

double BendingEnergy::energy(const MatX3& x) const {
    double total = 0.0;
    for (Index i = 0; i < num_rows(); ++i) {
        const auto r = residual(x, i, nullptr);
        double sq = 0.0;
        for (int ab = 0; ab < 3; ++ab) sq += kMultiplicity[ab] * r[ab].squaredNorm();
        total += 0.5 * m_row_weight[i] * sq;
    }
    return total;
}

void BendingEnergy::compute(const MatX3& x, Vec3* forces, const Parallelism& par) const {
    const MatX3i& T = m_topology.triangles();
    parallel_for(num_rows(), par, [&](Index i0, Index i1) {
        for (Index i = i0; i < i1; ++i) {
            Vec3 g;
            const auto r = residual(x, i, &g);
            const double w = m_row_weight[i];
            for (Index k = m_row_begin[i]; k < m_row_begin[i + 1]; ++k) {
                Vec3 f = Vec3::Zero();
                for (int ab = 0; ab < 3; ++ab) f -= kMultiplicity[ab] * m_stencil_coefficient[k][ab] * r[ab];
                forces[k] = w * f;
            }
            if (!m_curved[i] || g.isZero(0.0)) continue;
            // -dE/dx_v gains + w sum_ab m_ab (d(R b_ab)/dx_v)^T r_ab = w sum over fan triangles holding
            // v of g x e_v, e_v the triangle's edge opposite v (dN/dx_v = [e_v]x, N = sum of edge crosses).
            for (Index k = m_fan_begin[i]; k < m_fan_begin[i + 1]; ++k) {
                const Index f = m_fan_triangle[k];
                for (int c = 0; c < 3; ++c) {
                    const Vec3 e = x.row(T(f, (c + 2) % 3)) - x.row(T(f, (c + 1) % 3));
                    forces[m_fan_entry[k][c]] += w * g.cross(e);
                }
            }
        }
    });
}

}  // namespace muslin
