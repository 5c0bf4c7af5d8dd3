#pragma once
#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "muslin/common/types.hpp"

namespace muslin {

/// Per triangle pair (f, g), f < g, of one mesh: which of the 15 feature pairs between the two
/// triangles a self pass leaves out of its exact tests.  Bit c (0-2): vertex c of f against g;
/// bit 3 + c: vertex c of g against f; bit 6 + 3 i + j: edge i of f against edge j of g (the
/// triangles' vertex and edge orders of MeshPrimitives).  Asked about every leaf pair, so stored as
/// compressed rows: per triangle f its partners g in increasing order.
class FeaturePairMasks final {
public:
    using Mask = std::uint16_t;
    static constexpr Mask kAll = 0x7fff;
    static constexpr Mask vertex_of_first(int c) { return static_cast<Mask>(1u << c); }
    static constexpr Mask vertex_of_second(int c) { return static_cast<Mask>(1u << (3 + c)); }
    static constexpr Mask edges(int i, int j) { return static_cast<Mask>(1u << (6 + 3 * i + j)); }

    FeaturePairMasks() = default;
    /// From (f, g, mask) with 0 <= f < g < num_triangles, in any order, each pair once.
    FeaturePairMasks(std::vector<std::pair<std::array<Index, 2>, Mask>> pairs, Index num_triangles);

    /// The mask of (f, g); 0 (test everything) for a pair not in the set or f >= g.
    Mask find(Index f, Index g) const {
        if (f < 0 || f + 1 >= static_cast<Index>(m_offsets.size())) return 0;
        const Index* begin = m_partners.data() + m_offsets[f];
        const Index* end = m_partners.data() + m_offsets[f + 1];
        const Index* it = std::lower_bound(begin, end, g);
        return it != end && *it == g ? m_masks[static_cast<size_t>(it - m_partners.data())] : Mask{0};
    }
    Index size() const { return static_cast<Index>(m_partners.size()); }
    Index num_triangles() const { return static_cast<Index>(m_offsets.size()) - 1; }

private:
    std::vector<Index> m_offsets{0};
    std::vector<Index> m_partners;
    std::vector<Mask> m_masks;
};

}  // namespace muslin
