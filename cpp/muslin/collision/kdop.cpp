#include "muslin/collision/kdop.hpp"

namespace muslin {

// The engine uses KDop<18> (see bvh.hpp for the measurement); 6 and 26 stay instantiated so the
// comparison can be rerun (benchmarks/bench_kdop.py) and the tests cover every supported K.
template struct KDop<6>;
template struct KDop<18>;
template struct KDop<26>;

}  // namespace muslin
