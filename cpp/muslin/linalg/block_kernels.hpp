#pragma once
// The 3x3-block kernels of the solver: row-major blocks in storage precision Real (float or double),
// double vectors and sums.  Every matrix product of the engine (the partitioned symmetric SpMV,
// the SSOR sweeps, the AMG levels' products and smoother sweeps) is written once over this small
// interface; which instructions implement it is chosen here, at compile time, in one place:
//   AVX2 + FMA (the default -march=x86-64-v3 build): a block is three 4-lane double rows
//     (row k = B[3k..3k+2], lane 3 unused); B x_j accumulates lane-wise row products and sums the
//     lanes once per row, B^T x_i is three FMAs with x_i's components broadcast.  3-vectors move as
//     a 16-byte + an 8-byte access, always the same pair, so a row just written by a sweep is
//     read back through store forwarding (the masked loads/stores of an earlier AVX2 try defeated
//     it: docs/benchmarks.md, "SIMD 3x3-block kernels").
//   Anything else: scalar code of the same shape (GCC contracts it to FMAs).
// The two differ in rounding (order of the sums), each is deterministic, so results stay
// independent of the thread count in either build.
#include <cstddef>
#include <cstdint>

#if defined(__AVX2__) && defined(__FMA__) && !defined(MUSLIN_SCALAR_BLOCK_KERNELS)
#define MUSLIN_AVX2_BLOCK_KERNELS 1
#include <immintrin.h>
#endif

namespace muslin::detail {

/// Which way a loop walks the block array: rows ascending (products, forward sweeps) or
/// descending (backward sweeps).
enum class Walk { forward, backward };

/// Software prefetch of the block stream this far ahead of the block being read.  Out of cache
/// the hardware prefetcher alone left the SpMV at ~45% of the triad; 128 blocks (4.6 KB) ahead
/// brought it to ~80% (docs/benchmarks.md, "SIMD 3x3-block kernels").  A prefetch never faults,
/// so the address may run past either end of the array; it is formed as an integer for that reason.
#ifdef MUSLIN_PREFETCH_BLOCKS  // benchmarks only (benchmarks/block_kernel_micro.cpp)
inline constexpr std::ptrdiff_t kPrefetchBlocks = MUSLIN_PREFETCH_BLOCKS;
#else
inline constexpr std::ptrdiff_t kPrefetchBlocks = 128;
#endif
#ifdef MUSLIN_PREFETCH_LOCALITY  // benchmarks only: __builtin_prefetch's locality (3: all levels, 0: non-temporal)
inline constexpr int kPrefetchLocality = MUSLIN_PREFETCH_LOCALITY;
#else
inline constexpr int kPrefetchLocality = 3;
#endif

template <Walk walk, typename Real>
inline void prefetch_ahead(const Real* B) {
    constexpr std::ptrdiff_t offset = (walk == Walk::forward ? 1 : -1) * kPrefetchBlocks * 9 * std::ptrdiff_t(sizeof(Real));
    __builtin_prefetch(reinterpret_cast<const void*>(reinterpret_cast<std::uintptr_t>(B) + offset), 0, kPrefetchLocality);
}

#if MUSLIN_AVX2_BLOCK_KERNELS

/// Which kernels this build uses (benchmarks and reports).
inline constexpr const char* kBlockKernels = "avx2";

/// A 3-vector of doubles in lanes 0..2 of a register (lane 3: load3 leaves it zero, arithmetic
/// does not care; store3 never writes it).
struct Triple {
    __m256d v;
};
inline Triple load3(const double* p) {
    const __m128d xy = _mm_loadu_pd(p);
    const __m128d z = _mm_load_sd(p + 2);  // upper lane zero
    return {_mm256_insertf128_pd(_mm256_castpd128_pd256(xy), z, 1)};
}
inline void store3(double* p, Triple a) {
    _mm_storeu_pd(p, _mm256_castpd256_pd128(a.v));
    _mm_store_sd(p + 2, _mm256_extractf128_pd(a.v, 1));
}
inline Triple operator+(Triple a, Triple b) { return {_mm256_add_pd(a.v, b.v)}; }
inline Triple operator-(Triple a, Triple b) { return {_mm256_sub_pd(a.v, b.v)}; }
inline Triple operator*(double s, Triple a) { return {_mm256_mul_pd(_mm256_set1_pd(s), a.v)}; }

/// The rows of a block as double lanes: row k = (B[3k], B[3k+1], B[3k+2], *).  Reads only the
/// block's own 9 values (row 2 is loaded from B + 5 and rotated), never past it.
struct BlockRows {
    __m256d r0, r1, r2;
};
inline BlockRows load_rows(const float* B) {
    return {_mm256_cvtps_pd(_mm_loadu_ps(B)), _mm256_cvtps_pd(_mm_loadu_ps(B + 3)),
            _mm256_permute4x64_pd(_mm256_cvtps_pd(_mm_loadu_ps(B + 5)), _MM_SHUFFLE(0, 3, 2, 1))};
}
inline BlockRows load_rows(const double* B) {
    return {_mm256_loadu_pd(B), _mm256_loadu_pd(B + 3),
            _mm256_permute4x64_pd(_mm256_loadu_pd(B + 5), _MM_SHUFFLE(0, 3, 2, 1))};
}

/// x_i's components broadcast, for the transposed products of one row's blocks.
struct Broadcast {
    __m256d x, y, z;
    explicit Broadcast(const double* p)
        : x(_mm256_broadcast_sd(p)), y(_mm256_broadcast_sd(p + 1)), z(_mm256_broadcast_sd(p + 2)) {}
    /// B^T x for a block's rows.
    inline __m256d transpose_product(const BlockRows& b) const {
        return _mm256_fmadd_pd(b.r2, z, _mm256_fmadd_pd(b.r1, y, _mm256_mul_pd(b.r0, x)));
    }
};

/// Accumulates sum_k B_k x_k over the blocks of a row; optionally also scatters B_k^T x_i into y_k
/// (the symmetric kernel's lower triangle) from the same loaded rows.  Prefetches the block stream
/// in the loop's direction.
template <typename Real, Walk walk = Walk::forward>
struct RowAccumulator {
    __m256d a0 = _mm256_setzero_pd(), a1 = _mm256_setzero_pd(), a2 = _mm256_setzero_pd();

    inline void add_rows(const BlockRows& b, const double* x) {
        const __m256d xv = load3(x).v;  // lane 3 zero: the rows' lane 3 drops out
        a0 = _mm256_fmadd_pd(b.r0, xv, a0);
        a1 = _mm256_fmadd_pd(b.r1, xv, a1);
        a2 = _mm256_fmadd_pd(b.r2, xv, a2);
    }
    inline void add(const Real* B, const double* x) {
        prefetch_ahead<walk>(B);
        add_rows(load_rows(B), x);
    }
    /// add(B, x_j), and y_j += B^T x_i.
    inline void add_and_scatter(const Real* B, const double* xj, const Broadcast& xi, double* yj) {
        prefetch_ahead<walk>(B);
        const BlockRows b = load_rows(B);
        add_rows(b, xj);
        store3(yj, Triple{_mm256_add_pd(load3(yj).v, xi.transpose_product(b))});
    }
    /// The row's sums: lane k = the sum of a_k's lanes 0..2 (lane 3 of each is zero).
    inline Triple result() const {
        const __m256d h01 = _mm256_hadd_pd(a0, a1);  // a0[0]+a0[1], a1[0]+a1[1], a0[2]+a0[3], a1[2]+a1[3]
        const __m256d h22 = _mm256_hadd_pd(a2, a2);  // a2[0]+a2[1], same, a2[2]+a2[3], same
        const __m256d lo = _mm256_permute2f128_pd(h01, h22, 0x20);
        const __m256d hi = _mm256_permute2f128_pd(h01, h22, 0x31);
        return {_mm256_add_pd(lo, hi)};
    }
};

/// y_j -= B^T x_i (the SSOR forward sweep's scatter).
template <typename Real>
inline void subtract_transpose_product(const Real* B, const Broadcast& xi, double* yj) {
    prefetch_ahead<Walk::forward>(B);
    store3(yj, Triple{_mm256_sub_pd(load3(yj).v, xi.transpose_product(load_rows(B)))});
}

/// M x for a column-major double 3x3 (Eigen's Mat3 data, the diagonal-block inverses).
inline Triple column_major_product(const double* M, Triple x) {
    const __m256d c0 = _mm256_loadu_pd(M), c1 = _mm256_loadu_pd(M + 3), c2 = load3(M + 6).v;
    const __m256d x0 = _mm256_permute4x64_pd(x.v, 0x00), x1 = _mm256_permute4x64_pd(x.v, 0x55),
                  x2 = _mm256_permute4x64_pd(x.v, 0xAA);
    return {_mm256_fmadd_pd(c2, x2, _mm256_fmadd_pd(c1, x1, _mm256_mul_pd(c0, x0)))};
}

#else  // scalar kernels of the same shape

inline constexpr const char* kBlockKernels = "scalar";

/// A 3-vector of doubles passed by value between the kernels.
struct Triple {
    double x, y, z;
};
inline Triple load3(const double* p) { return {p[0], p[1], p[2]}; }
inline void store3(double* p, Triple a) {
    p[0] = a.x;
    p[1] = a.y;
    p[2] = a.z;
}
inline Triple operator+(Triple a, Triple b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Triple operator-(Triple a, Triple b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Triple operator*(double s, Triple a) { return {s * a.x, s * a.y, s * a.z}; }

/// x_i's components, for the transposed products of one row's blocks.
struct Broadcast {
    double x, y, z;
    explicit Broadcast(const double* p) : x(p[0]), y(p[1]), z(p[2]) {}
    /// B^T x for one block.
    template <typename Real>
    inline Triple transpose_product(const Real* B) const {
        return {double(B[0]) * x + double(B[3]) * y + double(B[6]) * z,
                double(B[1]) * x + double(B[4]) * y + double(B[7]) * z,
                double(B[2]) * x + double(B[5]) * y + double(B[8]) * z};
    }
};

/// Accumulates sum_k B_k x_k over the blocks of a row; optionally also scatters B_k^T x_i into y_k.
/// Prefetches the block stream in the loop's direction.
template <typename Real, Walk walk = Walk::forward>
struct RowAccumulator {
    double acc[3] = {0.0, 0.0, 0.0};
    inline void add(const Real* B, const double* x) {
        prefetch_ahead<walk>(B);
        const double x0 = x[0], x1 = x[1], x2 = x[2];
        acc[0] += double(B[0]) * x0 + double(B[1]) * x1 + double(B[2]) * x2;
        acc[1] += double(B[3]) * x0 + double(B[4]) * x1 + double(B[5]) * x2;
        acc[2] += double(B[6]) * x0 + double(B[7]) * x1 + double(B[8]) * x2;
    }
    /// add(B, x_j), and y_j += B^T x_i.
    inline void add_and_scatter(const Real* B, const double* xj, const Broadcast& xi, double* yj) {
        add(B, xj);
        store3(yj, load3(yj) + xi.transpose_product(B));
    }
    inline Triple result() const { return load3(acc); }
};

/// y_j -= B^T x_i (the SSOR forward sweep's scatter).
template <typename Real>
inline void subtract_transpose_product(const Real* B, const Broadcast& xi, double* yj) {
    prefetch_ahead<Walk::forward>(B);
    store3(yj, load3(yj) - xi.transpose_product(B));
}

/// M x for a column-major double 3x3 (Eigen's Mat3 data, the diagonal-block inverses).
inline Triple column_major_product(const double* M, Triple x) {
    return {M[0] * x.x + M[3] * x.y + M[6] * x.z, M[1] * x.x + M[4] * x.y + M[7] * x.z,
            M[2] * x.x + M[5] * x.y + M[8] * x.z};
}

#endif

/// y = B x for one block.
template <typename Real>
inline void block_mul(const Real* B, const double* x, double* y) {
    RowAccumulator<Real> acc;
    acc.add(B, x);
    store3(y, acc.result());
}

}  // namespace muslin::detail
