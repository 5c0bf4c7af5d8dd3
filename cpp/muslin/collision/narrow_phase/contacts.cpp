#include "muslin/collision/narrow_phase/contacts.hpp"

#include <algorithm>
#include <utility>

namespace muslin {

namespace {

template <class C, class Key>
void sort_unique(std::vector<C>& v, Key key) {
    std::sort(v.begin(), v.end(), [&](const C& x, const C& y) { return key(x) < key(y); });
    v.erase(std::unique(v.begin(), v.end(), [&](const C& x, const C& y) { return key(x) == key(y); }), v.end());
}

}  // namespace

void sort_contacts(ContactSet& contacts) {
    auto vt_key = [](const VertexTriangleContact& c) { return std::make_pair(c.vertex, c.triangle); };
    auto ee_key = [](const EdgeEdgeContact& c) { return std::make_pair(c.edge_a, c.edge_b); };
    sort_unique(contacts.vt, vt_key);
    sort_unique(contacts.tv, vt_key);
    sort_unique(contacts.ee, ee_key);
}

}  // namespace muslin
