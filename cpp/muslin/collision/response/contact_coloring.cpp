#include "muslin/collision/response/contact_coloring.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace muslin {

void ContactColoring::build(Index num_vertices, Index num_contacts,
                            const std::function<Vertices(Index contact)>& vertices_of, Order order) {
    m_color.assign(num_contacts, -1);
    std::vector<Vertices> vertices(num_contacts);
    for (Index c = 0; c < num_contacts; ++c) {
        vertices[c] = vertices_of(c);
        for (Index v : vertices[c])
            if (v >= num_vertices)
                throw std::out_of_range("ContactColoring: contact " + std::to_string(c) + " names vertex " +
                                        std::to_string(v) + " of " + std::to_string(num_vertices));
    }
    Index colors = 0, left = num_contacts;
    if (order == Order::kept) {
        // Per vertex the color of its latest contact so far (-1: none).
        std::vector<Index> last(num_vertices, -1);
        for (Index c = 0; c < num_contacts; ++c) {
            Index color = 0;
            for (Index v : vertices[c])
                if (v >= 0) color = std::max(color, last[v] + 1);
            for (Index v : vertices[c])
                if (v >= 0) last[v] = color;
            m_color[c] = color;
            colors = std::max(colors, color + 1);
        }
        left = 0;
    }
    // Greedy: rounds of 64 colors, one bit per color in each vertex's mask; a contact whose
    // vertices hold all 64 between them waits for the next round (a vertex in more than 64 contacts).
    if (left > 0) m_used.resize(num_vertices);
    for (Index round = 0; left > 0; ++round) {
        std::fill(m_used.begin(), m_used.end(), 0);
        Index highest = -1;
        for (Index c = 0; c < num_contacts; ++c) {
            if (m_color[c] >= 0) continue;
            std::uint64_t taken = 0;
            for (Index v : vertices[c])
                if (v >= 0) taken |= m_used[v];
            if (taken == ~std::uint64_t{0}) continue;
            const int bit = __builtin_ctzll(~taken);  // the lowest free color
            for (Index v : vertices[c])
                if (v >= 0) m_used[v] |= std::uint64_t{1} << bit;
            m_color[c] = colors + bit;
            highest = std::max<Index>(highest, bit);
            --left;
        }
        colors += highest + 1;
    }
    // Counting sort by color, stable: each color keeps the contacts' order.
    m_offsets.assign(colors + 1, 0);
    for (Index c = 0; c < num_contacts; ++c) ++m_offsets[m_color[c] + 1];
    for (Index k = 0; k < colors; ++k) m_offsets[k + 1] += m_offsets[k];
    m_order.resize(num_contacts);
    std::vector<Index> next(m_offsets.begin(), m_offsets.end() - 1);
    for (Index c = 0; c < num_contacts; ++c) m_order[next[m_color[c]]++] = c;
}

void ContactColoring::for_each(const Parallelism& par, const std::function<void(Index contact)>& apply,
                               CollisionStats& stats) const {
    const Index colors = num_colors();
    stats.impulse_colors += colors;
    // A team pays a barrier per color: worth it where the colors hold ~128 contacts per thread on
    // average (kept colors of long chains are many and small: those sweeps stay on one thread).
    const Index per_color = colors > 0 ? num_contacts() / colors : 0;
    run_team(par, per_color / 128, [&](const Team& team) {
        if (team.thread() == 0 && team.size() > 1) ++stats.parallel_sweeps;
        for (Index k = 0; k < colors; ++k) {
            const Index begin = m_offsets[k], n = m_offsets[k + 1] - begin;
            const auto [first, last] = team.share(n);
            for (Index i = first; i < last; ++i) apply(m_order[begin + i]);
            team.barrier();  // the next color may read what this one wrote
        }
    });
}

}  // namespace muslin
