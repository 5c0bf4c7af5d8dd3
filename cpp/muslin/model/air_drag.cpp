#include "muslin/model/air_drag.hpp"

#include "muslin/model/scene_model.hpp"

namespace muslin {

AirDrag::AirDrag(const SceneModel& model, double fallback, bool override_materials)
    : m_model(model), m_fallback(fallback) {
    const Index nv = model.num_vertices();
    m_normal.resize(nv);
    m_tangential.resize(nv);
    for (Index i = 0; i < nv; ++i) {
        const Material& mat = model.materials()[model.cloth_of_vertex(i)];
        const bool own = mat.has_own_drag() && !override_materials;
        m_normal[i] = own ? mat.drag_normal_n_s_m3 : fallback;
        m_tangential[i] = own ? mat.drag_tangential_n_s_m3 : fallback;
        m_isotropic = m_isotropic && !own;
        m_any = m_any || m_normal[i] > 0.0 || m_tangential[i] > 0.0;
    }
    if (m_isotropic) return;
    const MatX3i& T = model.topology().triangles();
    m_triangle_begin.assign(nv + 1, 0);
    for (Index f = 0; f < T.rows(); ++f)
        for (int c = 0; c < 3; ++c) ++m_triangle_begin[T(f, c) + 1];
    for (Index i = 0; i < nv; ++i) m_triangle_begin[i + 1] += m_triangle_begin[i];
    m_triangles.resize(m_triangle_begin[nv]);
    std::vector<Index> fill(m_triangle_begin.begin(), m_triangle_begin.end() - 1);
    for (Index f = 0; f < T.rows(); ++f)
        for (int c = 0; c < 3; ++c) m_triangles[fill[T(f, c)]++] = f;
}

void AirDrag::matrices(const MatX3& x, std::vector<Mat3>& out, const Parallelism& par) const {
    const Index nv = m_model.num_vertices();
    const VecX& area = m_model.vertex_area();
    out.resize(nv);
    if (m_isotropic) {
        for (Index i = 0; i < nv; ++i) out[i] = (m_fallback * area[i]) * Mat3::Identity();
        return;
    }
    const MatX3i& T = m_model.topology().triangles();
    parallel_for(nv, par, [&](Index i0, Index i1) {
        for (Index i = i0; i < i1; ++i) {
            Vec3 n = Vec3::Zero();
            for (Index k = m_triangle_begin[i]; k < m_triangle_begin[i + 1]; ++k) {
                const Index f = m_triangles[k];
                const Vec3 a = x.row(T(f, 0)), b = x.row(T(f, 1)), c = x.row(T(f, 2));
                n += (b - a).cross(c - a);  // twice the area vector: area-weighted
            }
            const double length = n.norm();
            const double ct = m_tangential[i], cn = m_normal[i];
            Mat3 D = ct * Mat3::Identity();
            if (length > 0.0) {
                n /= length;
                D += (cn - ct) * (n * n.transpose());
            } else {
                D = (cn + 2.0 * ct) / 3.0 * Mat3::Identity();  // no normal (collapsed): the mean
            }
            out[i] = area[i] * D;
        }
    });
}

}  // namespace muslin
