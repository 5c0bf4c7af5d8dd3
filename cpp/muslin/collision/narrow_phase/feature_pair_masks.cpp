#include "muslin/collision/narrow_phase/feature_pair_masks.hpp"

#include <stdexcept>
#include <string>

namespace muslin {

FeaturePairMasks::FeaturePairMasks(std::vector<std::pair<std::array<Index, 2>, Mask>> pairs, Index num_triangles) {
    std::sort(pairs.begin(), pairs.end());
    for (size_t i = 0; i < pairs.size(); ++i) {
        const auto [f, g] = pairs[i].first;
        if (!(0 <= f && f < g && g < num_triangles))
            throw std::invalid_argument("FeaturePairMasks: pair (" + std::to_string(f) + ", " + std::to_string(g) +
                                        ") is not f < g within " + std::to_string(num_triangles) + " triangles");
        if (i > 0 && pairs[i - 1].first == pairs[i].first)
            throw std::invalid_argument("FeaturePairMasks: pair (" + std::to_string(f) + ", " + std::to_string(g) +
                                        ") given twice");
    }
    m_offsets.assign(static_cast<size_t>(num_triangles) + 1, 0);
    m_partners.reserve(pairs.size());
    m_masks.reserve(pairs.size());
    for (const auto& [pair, mask] : pairs) {
        ++m_offsets[pair[0] + 1];
        m_partners.push_back(pair[1]);
        m_masks.push_back(mask);
    }
    for (Index f = 0; f < num_triangles; ++f) m_offsets[f + 1] += m_offsets[f];
}

}  // namespace muslin
