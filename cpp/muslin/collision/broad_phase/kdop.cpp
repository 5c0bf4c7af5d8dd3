#include "muslin/collision/broad_phase/kdop.hpp"

namespace muslin {

// The engine uses KDop<18> (see bvh.hpp for the measurement); 26 stays instantiated so the
// comparison can be rerun (benchmarks/bench_kdop.py) and the tests cover it.
template struct KDop<18>;
template struct KDop<26>;

}  // namespace muslin
