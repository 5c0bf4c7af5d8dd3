#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "muslin/collision/response/collision_stats.hpp"
#include "muslin/common/parallel.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

/// Independent sets of contacts, for applying impulses in parallel without losing determinism
/// (issue 13, must-have 4).  The impulses of BFA02 sec. 7.2-7.3 are applied one contact at a time
/// (Gauss-Seidel): each reads and changes the velocities of its vertices.  Contacts that share no
/// vertex the impulses move commute, so a color, a set of contacts no two of which share one, can
/// be applied in any order, or at once.  Colors are a function of the sorted contact list alone,
/// so the sweep, color after color, gives the same bits for any thread count, one thread included.
class ContactColoring final {
public:
    /// How colors are chosen, in the contacts' order.
    enum class Order {
        /// Each contact takes the smallest color no earlier contact sharing a vertex has: fewest
        /// colors, but a vertex's contacts may be applied in another order than the list's.
        greedy,
        /// Each contact takes the color after the last of the earlier contacts sharing a vertex
        /// with it: every vertex sees its contacts in list order, so the sweep equals the serial
        /// one bit for bit, with as many colors as the longest chain of contacts sharing vertices.
        kept,
    };
    /// The vertices a contact moves (unused entries < 0); vertices an impulse never moves (pinned,
    /// with 1 / m = 0) may be left out: contacts may read them concurrently.
    using Vertices = std::array<Index, 4>;

    /// Colors contacts 0 .. num_contacts - 1 over vertices 0 .. num_vertices - 1.
    void build(Index num_vertices, Index num_contacts, const std::function<Vertices(Index contact)>& vertices_of,
               Order order = Order::greedy);
    Index num_contacts() const { return static_cast<Index>(m_order.size()); }
    Index num_colors() const { return static_cast<Index>(m_offsets.size()) - 1; }
    /// Contacts of color k, in their order: [begin, end) of contacts().
    std::array<Index, 2> color_range(Index k) const { return {m_offsets[k], m_offsets[k + 1]}; }
    const std::vector<Index>& contacts() const { return m_order; }
    /// apply(contact) for every contact, color after color; within a color by up to par.threads
    /// threads (one team for the whole sweep; on the calling thread below ~128 contacts per color
    /// and thread, on average).
    /// Adds the colors to `stats.impulse_colors`, and counts a sweep run by 2+ threads in
    /// `stats.parallel_sweeps`.
    void for_each(const Parallelism& par, const std::function<void(Index contact)>& apply, CollisionStats& stats) const;

private:
    std::vector<Index> m_offsets{0};  ///< per color: start in m_order
    std::vector<Index> m_order;       ///< contacts by color, each color in contact order
    std::vector<std::uint64_t> m_used;  ///< scratch: per vertex, the colors of a round it already has
    std::vector<Index> m_color;         ///< scratch: per contact
};

}  // namespace muslin
