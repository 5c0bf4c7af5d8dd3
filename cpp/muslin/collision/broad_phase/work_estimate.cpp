#include "muslin/collision/broad_phase/work_estimate.hpp"

#include <algorithm>

namespace muslin {

namespace {

std::uint64_t mix(std::uint64_t z) {  // splitmix64's finalizer: spreads the (a, b) keys' low bits
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

}  // namespace

std::int64_t WorkEstimate::lookup(Index a, Index b) const {
    if (m_slots.empty()) return 0;
    const std::uint64_t k = key(a, b);
    const size_t mask = m_slots.size() - 1;
    for (size_t h = mix(k) & mask;; h = (h + 1) & mask) {
        const std::uint32_t slot = m_slots[h];
        if (slot == 0) return 0;
        if (m_entries[slot - 1].first == k) return m_entries[slot - 1].second;
    }
}

void WorkEstimate::replace(std::vector<std::pair<std::uint64_t, std::int64_t>> entries, std::int64_t total) {
    std::sort(entries.begin(), entries.end());
    m_entries = std::move(entries);
    m_total = total;
    size_t capacity = 16;
    while (capacity < 2 * m_entries.size()) capacity *= 2;
    m_slots.assign(capacity, 0);
    const size_t mask = capacity - 1;
    for (size_t e = 0; e < m_entries.size(); ++e) {
        size_t h = mix(m_entries[e].first) & mask;
        while (m_slots[h] != 0) h = (h + 1) & mask;
        m_slots[h] = static_cast<std::uint32_t>(e + 1);
    }
}

}  // namespace muslin
