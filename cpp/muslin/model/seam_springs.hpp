#pragma once
#include <array>
#include <vector>

#include "muslin/common/types.hpp"

namespace muslin {

/// Open seams (issue 15): each pair (a, b) of vertices to be sewn is pulled together by a
/// zero-length spring of stiffness k (N/m),
///
///     E = sum_pairs (k / 2) |x_a - x_b|^2,   f_a = -k (x_a - x_b),   f_b = -f_a,
///
/// whose Hessian is constant, k [I -I; -I I] per pair (symmetric positive semi-definite), so the
/// implicit step assembles it once beside the bending stiffness, with the (a, b) blocks in the
/// step matrix's pattern; the step is then exact backward Euler for the spring (Blender's sewing
/// springs, made implicit as Baraff and Witkin 1998 do for every spring).  Once a seam is welded
/// (muslin.seams) its pairs are merged vertices and carry no spring.
class SeamSprings final {
public:
    SeamSprings() = default;
    /// pairs: global vertex indices, a != b; stiffness: one value per pair, N/m.
    SeamSprings(std::vector<std::array<Index, 2>> pairs, std::vector<double> stiffness);

    Index num_pairs() const { return static_cast<Index>(m_pairs.size()); }
    const std::vector<std::array<Index, 2>>& pairs() const { return m_pairs; }
    const std::vector<double>& stiffness() const { return m_stiffness; }

    double energy(const MatX3& x) const;
    /// Forces -dE/dx, two per pair (forces[2p] on pairs()[p][0], forces[2p + 1] on pairs()[p][1]).
    void compute(const MatX3& x, Vec3* forces) const;
    /// Calls visit(v_a, v_c, q) for the constant Hessian's blocks q I3: (a, a) and (b, b) with
    /// q = k, (a, b) with q = -k, per pair.
    template <class Visit>
    void for_each_hessian_block(Visit&& visit) const {
        for (size_t p = 0; p < m_pairs.size(); ++p) {
            visit(m_pairs[p][0], m_pairs[p][0], m_stiffness[p]);
            visit(m_pairs[p][1], m_pairs[p][1], m_stiffness[p]);
            visit(m_pairs[p][0], m_pairs[p][1], -m_stiffness[p]);
        }
    }

private:
    std::vector<std::array<Index, 2>> m_pairs;
    std::vector<double> m_stiffness;
};

}  // namespace muslin
