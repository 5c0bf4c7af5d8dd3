#include "muslin/model/seam_springs.hpp"

#include <stdexcept>
#include <string>

namespace muslin {

SeamSprings::SeamSprings(std::vector<std::array<Index, 2>> pairs, std::vector<double> stiffness)
    : m_pairs(std::move(pairs)), m_stiffness(std::move(stiffness)) {
    if (m_stiffness.size() != m_pairs.size())
        throw std::invalid_argument("SeamSprings: one stiffness per pair");
    for (const auto& p : m_pairs)
        if (p[0] == p[1])
            throw std::invalid_argument("seam pair (" + std::to_string(p[0]) + ", " + std::to_string(p[1]) +
                                        ") joins a vertex to itself: sew two different vertices");
}

double SeamSprings::energy(const MatX3& x) const {
    double e = 0.0;
    for (size_t p = 0; p < m_pairs.size(); ++p)
        e += 0.5 * m_stiffness[p] * (x.row(m_pairs[p][0]) - x.row(m_pairs[p][1])).squaredNorm();
    return e;
}

void SeamSprings::compute(const MatX3& x, Vec3* forces) const {
    for (size_t p = 0; p < m_pairs.size(); ++p) {
        const Vec3 f = -m_stiffness[p] * (x.row(m_pairs[p][0]) - x.row(m_pairs[p][1])).transpose();
        forces[2 * p] = f;
        forces[2 * p + 1] = -f;
    }
}

}  // namespace muslin
