#include "muslin/collision/broad_phase/traversal_settings.hpp"

#include <stdexcept>

namespace muslin {

SplitStrategy split_strategy_from_name(const std::string& name) {
    if (name == "leftmost") return SplitStrategy::leftmost;
    if (name == "randomized") return SplitStrategy::randomized;
    if (name == "work_estimate") return SplitStrategy::work_estimate;
    throw std::invalid_argument("collision_strategy must be 'work_estimate', 'randomized' or 'leftmost'; got '" + name + "'");
}

const char* split_strategy_name(SplitStrategy strategy) {
    switch (strategy) {
        case SplitStrategy::leftmost: return "leftmost";
        case SplitStrategy::randomized: return "randomized";
        case SplitStrategy::work_estimate: return "work_estimate";
    }
    return "?";
}

}  // namespace muslin
