#pragma once
#include <array>
#include <cstdint>
#include <cstring>
#include <limits>

#include "muslin/common/types.hpp"

// The overlap test, the traversals' innermost operation, is chosen here at compile time, in one
// place, as the linalg block kernels are (linalg/block_kernels.hpp):
//   AVX2 (the default -march=x86-64-v3 build): the K/2 slabs compared eight at a time, branch-free,
//     the last group of eight overlapping the one before it when K/2 is not a multiple of 8 (18-DOP:
//     slabs 0-7, 1-8), so no load runs past the arrays;
//   anything else (or -DMUSLIN_SCALAR_KDOP): the scalar slab loop with its early exit.
// Both give the same answer for every input (the comparisons are the same, ordered and NaN-false),
// so the traversals' pairs, and with them the simulation, do not depend on the build.
#if defined(__AVX2__) && !defined(MUSLIN_SCALAR_KDOP)
#define MUSLIN_AVX2_KDOP 1
#include <immintrin.h>
#endif

namespace muslin {

/// The largest float <= d and the smallest float >= d (NaN stays NaN, infinities stay): the k-DOP
/// bounds are stored in float, rounded outwards from the double projections, so a stored volume
/// always contains the exact one.  Branch-free (the refit rounds every slab of every leaf): where
/// the nearest float lies above d, the next one down, by integer steps of the bits (+0 taken as -0,
/// whose next one down is the smallest negative subnormal).
inline float float_at_or_below(double d) {
    const float nearest = static_cast<float>(d);
    std::int32_t bits;
    std::memcpy(&bits, &nearest, sizeof bits);
    const std::int32_t signed_zero = bits == 0 ? std::numeric_limits<std::int32_t>::min() : bits;
    const std::int32_t down_bits = signed_zero - (signed_zero < 0 ? -1 : 1);  // magnitude down if > 0, up if < 0
    float down;
    std::memcpy(&down, &down_bits, sizeof down);
    return static_cast<double>(nearest) > d ? down : nearest;
}
inline float float_at_or_above(double d) { return -float_at_or_below(-d); }

/// Which overlap test this build uses (benchmarks and reports): "avx2" or "scalar".
#if MUSLIN_AVX2_KDOP
inline constexpr const char* kKdopOverlap = "avx2";
#else
inline constexpr const char* kKdopOverlap = "scalar";
#endif

/// Discrete oriented polytope with K faces (K/2 fixed slab directions; Klosowski et al. 1998,
/// paper sec. 3.2).  Directions are the integer vectors below, deliberately *not* normalised, so a
/// projection is a plain sum of coordinates (exact to rounding of one or two additions):
///   K = 18: x, y, z, x+y, x-y, x+z, x-z, y+z, y-z
///   K = 26: + (x+y)+z, (x+y)-z, (x-y)+z, (x-y)-z
/// An empty KDop (lo = +inf, hi = -inf) overlaps nothing.  Units: metres along each direction
/// times the direction's length.
///
/// The bounds are floats, rounded outwards from the double projections (float_at_or_below /
/// _above): half the bytes of doubles for the traversals and refits to move (72 instead of 144 per
/// 18-DOP, measured: docs/benchmarks.md), and a volume still contains its points exactly, so two
/// volumes overlap wherever the exact ones do (a float step is 0.06 um 1 m from the origin).
template <int K>
struct KDop {
    static_assert(K == 18 || K == 26, "KDop supports K = 18 or 26");
    static constexpr int num_axes = K / 2;

    std::array<float, num_axes> lo;
    std::array<float, num_axes> hi;

    KDop() { clear(); }

    void clear() {
        lo.fill(std::numeric_limits<float>::infinity());
        hi.fill(-std::numeric_limits<float>::infinity());
    }

    /// Projections of p onto the K/2 directions, in the order listed above.
    static std::array<double, num_axes> project(const Vec3& p) {
        std::array<double, num_axes> d;
        const double x = p[0], y = p[1], z = p[2];
        d[0] = x;
        d[1] = y;
        d[2] = z;
        d[3] = x + y;
        d[4] = x - y;
        d[5] = x + z;
        d[6] = x - z;
        d[7] = y + z;
        d[8] = y - z;
        if constexpr (K == 26) {
            d[9] = (x + y) + z;
            d[10] = (x + y) - z;
            d[11] = (x - y) + z;
            d[12] = (x - y) - z;
        }
        return d;
    }

    /// Length of each direction vector: a ball of radius r spans r * length along it.
    static constexpr std::array<double, num_axes> axis_lengths() {
        std::array<double, num_axes> l{};
        constexpr double s2 = 1.4142135623730951;  // sqrt(2), correctly rounded
        constexpr double s3 = 1.7320508075688772;  // sqrt(3), correctly rounded
        for (int i = 0; i < num_axes; ++i) l[i] = i < 3 ? 1.0 : (i < 9 ? s2 : s3);
        return l;
    }

    void extend(const Vec3& p) {
        const auto d = project(p);
        for (int i = 0; i < num_axes; ++i) {
            const float below = float_at_or_below(d[i]), above = float_at_or_above(d[i]);
            lo[i] = below < lo[i] ? below : lo[i];
            hi[i] = above > hi[i] ? above : hi[i];
        }
    }

    void extend(const KDop& o) {
        for (int i = 0; i < num_axes; ++i) {
            lo[i] = o.lo[i] < lo[i] ? o.lo[i] : lo[i];
            hi[i] = o.hi[i] > hi[i] ? o.hi[i] : hi[i];
        }
    }

    /// Grows every slab by the precomputed per-axis amounts (margin * axis length), in double,
    /// rounded outwards.
    void inflate(const std::array<double, num_axes>& amount) {
        for (int i = 0; i < num_axes; ++i) {
            lo[i] = float_at_or_below(static_cast<double>(lo[i]) - amount[i]);
            hi[i] = float_at_or_above(static_cast<double>(hi[i]) + amount[i]);
        }
    }

    /// The exact (double) bounds `lo_d`, `hi_d` grown by `amount`, rounded outwards once.
    void assign_inflated(const std::array<double, num_axes>& lo_d, const std::array<double, num_axes>& hi_d,
                         const std::array<double, num_axes>& amount) {
        for (int i = 0; i < num_axes; ++i) {
            lo[i] = float_at_or_below(lo_d[i] - amount[i]);
            hi[i] = float_at_or_above(hi_d[i] + amount[i]);
        }
    }

    /// Closed-interval overlap on every slab (touching counts as overlapping).
    bool overlaps(const KDop& o) const {
#if MUSLIN_AVX2_KDOP
        return overlaps_avx2(o);
#else
        return overlaps_scalar(o);
#endif
    }

    /// The scalar test, in every build (the reference the AVX2 test is checked against).
    bool overlaps_scalar(const KDop& o) const {
        for (int i = 0; i < num_axes; ++i)
            if (lo[i] > o.hi[i] || o.lo[i] > hi[i]) return false;
        return true;
    }

#if MUSLIN_AVX2_KDOP
    /// Separated on slabs [first, first + 8): a lane is set where lo > o.hi or o.lo > hi.
    __m256 separated8(const KDop& o, int first) const {
        const __m256 a = _mm256_cmp_ps(_mm256_loadu_ps(lo.data() + first), _mm256_loadu_ps(o.hi.data() + first), _CMP_GT_OQ);
        const __m256 b = _mm256_cmp_ps(_mm256_loadu_ps(o.lo.data() + first), _mm256_loadu_ps(hi.data() + first), _CMP_GT_OQ);
        return _mm256_or_ps(a, b);
    }
    bool overlaps_avx2(const KDop& o) const {
        static_assert(num_axes >= 8, "groups of eight slabs");
        __m256 separated = separated8(o, 0);
        for (int first = 8; first + 8 <= num_axes; first += 8) separated = _mm256_or_ps(separated, separated8(o, first));
        if constexpr (num_axes % 8 != 0) separated = _mm256_or_ps(separated, separated8(o, num_axes - 8));
        return _mm256_movemask_ps(separated) == 0;
    }
#endif
};

}  // namespace muslin
