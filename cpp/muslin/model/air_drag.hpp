#pragma once
#include <vector>

#include "muslin/common/parallel.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

class SceneModel;

/// Linear air drag per material with a normal and a tangential part (issue 12 item 5): at vertex i,
/// of lumped area A_i and unit normal n_i (area-weighted mean of its triangles' normals),
///     f_i = -D_i (v_i - w_i),   D_i = A_i ( c_t I + (c_n - c_t) n_i n_i^T ),
/// so a sheet falling flat meets c_n and one sliding through the air edge-on c_t.  The integrator
/// takes it implicitly (D is symmetric positive semi-definite).  Materials without drag of their own
/// (Material::has_own_drag false), and every material when `override_materials`, use the simulator's
/// isotropic coefficient for both parts, D_i = c A_i I, the drag of before issue 12.
class AirDrag final {
public:
    AirDrag(const SceneModel& model, double fallback, bool override_materials);

    /// True when every vertex's drag is c A_i I with the one fallback coefficient: the integrator
    /// then keeps its scalar path (bit for bit as before per-material drag).
    bool isotropic() const { return m_isotropic; }
    double fallback() const { return m_fallback; }
    /// Whether any vertex has a positive coefficient.
    bool any() const { return m_any; }

    /// Per-vertex drag matrices D_i at positions x (#V x 3), parallel over vertices (each gathers
    /// its own triangles in a fixed order: thread-independent).
    void matrices(const MatX3& x, std::vector<Mat3>& out, const Parallelism& par) const;

private:
    const SceneModel& m_model;
    double m_fallback;
    bool m_isotropic = true, m_any = false;
    std::vector<double> m_normal, m_tangential;  ///< per vertex, N*s/m^3
    std::vector<Index> m_triangle_begin, m_triangles;  ///< vertex -> incident triangles (CSR)
};

}  // namespace muslin
