#include "muslin/collision/collider.hpp"

#include <cmath>
#include <stdexcept>

namespace muslin {

void ColliderDesc::validate(Index index) const {
    const std::string who = "collider " + std::to_string(index) + " ('" + name + "')";
    auto fail = [&](const std::string& what) { throw std::invalid_argument(who + ": " + what); };
    if (vertices.rows() == 0 || triangles.rows() == 0)
        fail("is empty (" + std::to_string(vertices.rows()) + " vertices, " + std::to_string(triangles.rows()) +
             " triangles): pass at least one triangle");
    for (Index i = 0; i < vertices.rows(); ++i)
        if (!vertices.row(i).allFinite())
            fail("vertex " + std::to_string(i) + " has a NaN or infinite coordinate: pass finite positions in metres");
    for (Index f = 0; f < triangles.rows(); ++f)
        for (int c = 0; c < 3; ++c)
            if (triangles(f, c) < 0 || triangles(f, c) >= vertices.rows())
                fail("triangle " + std::to_string(f) + " uses vertex " + std::to_string(triangles(f, c)) +
                     ", out of range for " + std::to_string(vertices.rows()) + " vertices: indices must be 0-based");
    // A triangle naming one vertex twice has no plane or normal (the contact and CCD tests divide by
    // its area); cloths refuse it the same way (mesh/topology.cpp).
    for (Index f = 0; f < triangles.rows(); ++f) {
        const Index a = triangles(f, 0), b = triangles(f, 1), c = triangles(f, 2);
        if (a == b || b == c || a == c)
            fail("triangle " + std::to_string(f) + " [" + std::to_string(a) + ", " + std::to_string(b) + ", " +
                 std::to_string(c) + "] repeats a vertex (degenerate): remove it");
    }
    if (!(std::isfinite(contact_distance_m) && contact_distance_m > 0.0 && contact_distance_m <= 1.0))
        fail("contact_distance_m must be in (0, 1] metres (e.g. 0.005); got " + std::to_string(contact_distance_m));
    if (!(std::isfinite(friction) && friction >= 0.0 && friction <= 100.0))
        fail("friction must be a Coulomb coefficient in [0, 100] (e.g. 0.3); got " + std::to_string(friction));
}

Collider::Collider(const ColliderDesc& desc, Index index)
    : m_name(desc.name),
      m_contact_distance(desc.contact_distance_m),
      m_friction(desc.friction),
      m_one_sided(desc.one_sided),
      m_primitives((desc.validate(index), desc.triangles)),
      m_bvh(desc.vertices, desc.triangles),
      m_frame_start(desc.vertices),
      m_frame_end(desc.vertices),
      m_x0(desc.vertices),
      m_x1(desc.vertices) {}

void Collider::set_frame_target(const MatX3& x_end) {
    if (x_end.rows() != m_frame_start.rows())
        throw std::invalid_argument("collider '" + m_name + "': new positions have " + std::to_string(x_end.rows()) +
                                    " rows but the collider has " + std::to_string(m_frame_start.rows()) +
                                    " vertices: pass #V x 3 positions in the order it was created with");
    if (!x_end.allFinite())
        throw std::invalid_argument("collider '" + m_name + "': new positions contain NaN or infinite values");
    m_frame_end = x_end;
    m_moving = true;
}

bool Collider::begin_step(double w0, double w1, double margin_m, const Parallelism& par) {
    if (!m_moving && margin_m == m_refit_margin) return false;
    if (m_moving) {
        m_x0 = (w0 == 0.0) ? m_frame_start : MatX3((1.0 - w0) * m_frame_start + w0 * m_frame_end);
        m_x1 = (w1 == 1.0) ? m_frame_end : MatX3((1.0 - w1) * m_frame_start + w1 * m_frame_end);
        m_step_motion = m_x0.rows() > 0 ? (m_x1 - m_x0).rowwise().norm().maxCoeff() : 0.0;
    }
    m_bvh.refit(m_x0, m_x1, margin_m, par);
    m_refit_margin = margin_m;
    return true;
}

void Collider::end_frame() {
    if (!m_moving) return;
    m_frame_start = m_frame_end;
    m_x0 = m_x1 = m_frame_end;
    m_moving = false;
    m_step_motion = 0.0;
    m_refit_margin = -1.0;  // refit once more at rest
}

void Collider::restart_at(const MatX3& x) {
    set_frame_target(x);  // validates
    m_frame_start = x;
    end_frame();
}

Vec3 Collider::velocity(Index f, const Vec3& weights, double h) const {
    if (!m_moving) return Vec3::Zero();
    const MatX3i& t = m_primitives.triangles();
    Vec3 d = Vec3::Zero();
    for (int c = 0; c < 3; ++c) d += weights[c] * (m_x1.row(t(f, c)) - m_x0.row(t(f, c))).transpose();
    return d / h;
}

Vec3 Collider::velocity_of_vertex(Index v, double h) const {
    if (!m_moving) return Vec3::Zero();
    return (m_x1.row(v) - m_x0.row(v)).transpose() / h;
}

namespace {
/// Faces meeting at more than ~10 degrees make a feature (cos 10 degrees = 0.985).
constexpr double kSmoothCosine = 0.985;
constexpr double kFlatSine = 1e-6;
}  // namespace

Vec3 Collider::face_normal(Index f) const {
    const MatX3i& t = m_primitives.triangles();
    const Vec3 a = m_x0.row(t(f, 0)).transpose();
    return (m_x0.row(t(f, 1)).transpose() - a).cross(m_x0.row(t(f, 2)).transpose() - a);
}

Vec3 Collider::front_normal(Index f) const {
    const Vec3 n = face_normal(f);
    return n.squaredNorm() > 0.0 ? Vec3(n.normalized()) : Vec3::Zero();
}

bool Collider::pushes_to_front(int kind, Index feature, const Vec3& normal) const {
    if (!m_one_sided) return true;
    if (kind == 0) return face_normal(feature).dot(normal) >= 0.0;
    const auto [begin, end] = kind == 1 ? m_primitives.triangles_of_vertex(feature) : m_primitives.triangles_of_edge(feature);
    Vec3 front = Vec3::Zero();
    for (const Index* f = begin; f != end; ++f) front += face_normal(*f);
    return front.dot(normal) >= 0.0;
}

bool Collider::is_sharp_edge(Index edge) const {
    const auto [begin, end] = m_primitives.triangles_of_edge(edge);
    if (end - begin != 2) return true;
    const Vec3 n0 = face_normal(begin[0]), n1 = face_normal(begin[1]);
    return n0.dot(n1) < kSmoothCosine * n0.norm() * n1.norm();
}

bool Collider::is_convex_edge_towards(Index edge, const Vec3& p) const {
    const auto [begin, end] = m_primitives.triangles_of_edge(edge);
    if (end - begin != 2) return true;
    const auto& e = m_primitives.edges()[edge];
    const MatX3i& t = m_primitives.triangles();
    auto runs_forward = [&](Index f) {  // the edge runs e[0] -> e[1] in f's winding
        for (int q = 0; q < 3; ++q)
            if (t(f, q) == e[0]) return t(f, (q + 1) % 3) == e[1];
        return false;
    };
    if (runs_forward(begin[0]) == runs_forward(begin[1])) return true;
    Index opposite = -1;
    for (int q = 0; q < 3; ++q)
        if (t(begin[1], q) != e[0] && t(begin[1], q) != e[1]) opposite = t(begin[1], q);
    if (opposite < 0) return true;  // a triangle repeating a vertex (ColliderDesc::validate refuses them)
    const Vec3 a = m_x0.row(e[0]).transpose();
    const Vec3 n0 = face_normal(begin[0]), n1 = face_normal(begin[1]);
    const Vec3 to_opposite = m_x0.row(opposite).transpose() - a;
    // Below ~1e-6 rad the faces are one plane (rounding of a rotated flat mesh).
    const double bend = n0.dot(to_opposite);
    if (!(std::abs(bend) > kFlatSine * n0.norm() * to_opposite.norm())) return false;
    const Vec3 d = p - a;
    if (bend < 0.0) return n0.dot(d) > 0.0 || n1.dot(d) > 0.0;  // convex from the front: p in front of either face
    return n0.dot(d) < 0.0 || n1.dot(d) < 0.0;                  // convex from the back: p behind either
}

bool Collider::is_convex_vertex_towards(Index v, const Vec3& p) const {
    const auto [begin, end] = m_primitives.triangles_of_vertex(v);
    for (const Index* f = begin; f != end; ++f)
        for (Index e : m_primitives.triangle_edges(*f)) {
            const auto& ends = m_primitives.edges()[e];
            // Each edge of v once: from its first triangle (an interior edge has two around v).
            if (ends[0] != v && ends[1] != v) continue;
            if (*m_primitives.triangles_of_edge(e).first != *f) continue;
            if (is_sharp_edge(e) || is_convex_edge_towards(e, p)) return true;
        }
    return false;
}

}  // namespace muslin
