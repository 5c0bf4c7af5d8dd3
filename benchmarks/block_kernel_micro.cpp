// Microbenchmark of the symmetric 3x3-block SpMV kernel against memory bandwidth, one thread, in
// one process (docs/benchmarks.md, "SIMD 3x3-block kernels"): a synthetic upper-triangle block
// matrix shaped like a cloth sheet's (rows of a grid, 2-ring neighbours), the STREAM triad, a plain
// read of the matrix stream, and the SpMV with the engine's kernels (block_kernels.hpp) and with
// the former scalar kernel (no prefetch).  -DMUSLIN_PREFETCH_BLOCKS=K sets the kernels' prefetch
// distance (0: none), -DMUSLIN_PREFETCH_LOCALITY=L its __builtin_prefetch locality (default 3);
// -DMUSLIN_SCALAR_BLOCK_KERNELS builds the scalar kernels.
//
//   g++ -O3 -march=x86-64-v3 -I cpp benchmarks/block_kernel_micro.cpp -o /tmp/block_kernel_micro
//   /tmp/block_kernel_micro [grid side, default 501] [repeats, default 10]
#include <immintrin.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "muslin/linalg/block_kernels.hpp"

using Clock = std::chrono::steady_clock;

namespace {

struct Matrix {
    int n = 0;
    std::vector<int> row_begin, cols;
    std::vector<float> values;
};

Matrix grid_matrix(int side) {
    Matrix A;
    A.n = side * side;
    A.row_begin.push_back(0);
    for (int r = 0; r < side; ++r)
        for (int c = 0; c < side; ++c) {
            const int i = r * side + c;
            A.cols.push_back(i);  // diagonal first
            for (int dr = 0; dr <= 2; ++dr)
                for (int dc = -2; dc <= 2; ++dc) {
                    if (dr == 0 && dc <= 0) continue;
                    if (std::abs(dr) + std::abs(dc) > 3) continue;
                    const int rr = r + dr, cc = c + dc;
                    if (rr >= side || cc < 0 || cc >= side) continue;
                    A.cols.push_back(rr * side + cc);
                }
            A.row_begin.push_back(int(A.cols.size()));
        }
    A.values.resize(9 * A.cols.size());
    for (size_t k = 0; k < A.values.size(); ++k) A.values[k] = float(1.0 + 0.001 * double(k % 97));
    return A;
}

template <class F>
double best_seconds(int repeats, F&& f) {
    double best = 1e300;
    for (int r = 0; r < repeats; ++r) {
        const auto t0 = Clock::now();
        f();
        best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
    }
    return best;
}

/// The former scalar kernel (main before the SIMD kernels).
void spmv_scalar(const Matrix& A, const double* x, double* y) {
    std::fill(y, y + 3 * size_t(A.n), 0.0);
    const float* v = A.values.data();
    for (int i = 0; i < A.n; ++i) {
        const double* xi = x + 3 * size_t(i);
        double a0 = 0, a1 = 0, a2 = 0;
        for (int s = A.row_begin[i]; s < A.row_begin[i + 1]; ++s) {
            const float* B = v + 9 * size_t(s);
            const double* xj = x + 3 * size_t(A.cols[s]);
            a0 += double(B[0]) * xj[0] + double(B[1]) * xj[1] + double(B[2]) * xj[2];
            a1 += double(B[3]) * xj[0] + double(B[4]) * xj[1] + double(B[5]) * xj[2];
            a2 += double(B[6]) * xj[0] + double(B[7]) * xj[1] + double(B[8]) * xj[2];
            if (s == A.row_begin[i]) continue;
            double* yj = y + 3 * size_t(A.cols[s]);
            yj[0] += double(B[0]) * xi[0] + double(B[3]) * xi[1] + double(B[6]) * xi[2];
            yj[1] += double(B[1]) * xi[0] + double(B[4]) * xi[1] + double(B[7]) * xi[2];
            yj[2] += double(B[2]) * xi[0] + double(B[5]) * xi[1] + double(B[8]) * xi[2];
        }
        y[3 * size_t(i)] += a0;
        y[3 * size_t(i) + 1] += a1;
        y[3 * size_t(i) + 2] += a2;
    }
}

/// The engine's kernel shape (PartitionedMatrix::multiply_add_rows).
void spmv_engine(const Matrix& A, const double* x, double* y) {
    using namespace muslin::detail;
    std::fill(y, y + 3 * size_t(A.n), 0.0);
    const float* v = A.values.data();
    for (int i = 0; i < A.n; ++i) {
        const double* xi = x + 3 * size_t(i);
        const int s0 = A.row_begin[i], s1 = A.row_begin[i + 1];
        RowAccumulator<float> acc;
        acc.add(v + 9 * size_t(s0), xi);
        const Broadcast xb(xi);
        for (int s = s0 + 1; s < s1; ++s) {
            const size_t j = 3 * size_t(A.cols[s]);
            acc.add_and_scatter(v + 9 * size_t(s), x + j, xb, y + j);
        }
        double* yi = y + 3 * size_t(i);
        store3(yi, load3(yi) + acc.result());
    }
}

double read_stream(const Matrix& A, bool prefetch) {
    const float* v = A.values.data();
    const size_t m = A.values.size() / 8 * 8;
    __m256 s = _mm256_setzero_ps();
    __m256i c = _mm256_setzero_si256();
    for (size_t k = 0; k < m; k += 8) {
        if (prefetch) muslin::detail::prefetch_ahead<muslin::detail::Walk::forward>(v + k);
        s = _mm256_add_ps(s, _mm256_loadu_ps(v + k));
    }
    for (size_t k = 0; k + 8 <= A.cols.size(); k += 8)
        c = _mm256_add_epi32(c, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(A.cols.data() + k)));
    alignas(32) float out[8];
    alignas(32) int outc[8];
    _mm256_store_ps(out, s);
    _mm256_store_si256(reinterpret_cast<__m256i*>(outc), c);
    return out[0] + outc[0];
}

}  // namespace

int main(int argc, char** argv) {
    const int side = argc > 1 ? std::atoi(argv[1]) : 501;
    const int repeats = argc > 2 ? std::atoi(argv[2]) : 10;
    const Matrix A = grid_matrix(side);
    const size_t n3 = 3 * size_t(A.n), blocks = A.cols.size();
    std::vector<double> x(n3), y(n3), y2(n3);
    for (size_t k = 0; k < n3; ++k) x[k] = 1.0 + 0.01 * double(k % 13);
    const double bytes = double(blocks) * 40.0 + 2.0 * 8.0 * double(n3);

    const size_t tn = 40'000'000;
    std::vector<double> a(tn, 0.0), b(tn, 1.0), c(tn, 2.0);
    const double t_triad = best_seconds(std::max(3, repeats / 2), [&] {
        double* __restrict pa = a.data();
        const double* __restrict pb = b.data();
        const double* __restrict pc = c.data();
        for (size_t k = 0; k < tn; ++k) pa[k] = pb[k] + 3.0 * pc[k];
    });
    const double triad = 24.0 * double(tn) / t_triad * 1e-9;
    volatile double sink = 0;
    const double t_read = best_seconds(repeats, [&] { sink = sink + read_stream(A, false); });
    const double t_read_pf = best_seconds(repeats, [&] { sink = sink + read_stream(A, true); });
    const double t_scalar = best_seconds(repeats, [&] { spmv_scalar(A, x.data(), y.data()); });
    const double t_engine = best_seconds(repeats, [&] { spmv_engine(A, x.data(), y2.data()); });

    double diff = 0, scale = 0;
    for (size_t k = 0; k < n3; ++k) {
        diff = std::max(diff, std::abs(y[k] - y2[k]));
        scale = std::max(scale, std::abs(y[k]));
    }
    std::printf("kernels %s, prefetch %td blocks ahead, %d vertices, %zu stored blocks (%.1f MB matrix), max |diff|/|y| %.1e\n",
                muslin::detail::kBlockKernels, muslin::detail::kPrefetchBlocks, A.n, blocks, double(blocks) * 40e-6, diff / scale);
    std::printf("triad                %6.2f GB/s\n", triad);
    std::printf("read matrix stream   %6.2f GB/s (%.0f%% of triad)\n", double(blocks) * 40.0 / t_read * 1e-9,
                100.0 * double(blocks) * 40.0 / t_read * 1e-9 / triad);
    std::printf("read + prefetch       %6.2f GB/s (%.0f%% of triad)\n", double(blocks) * 40.0 / t_read_pf * 1e-9,
                100.0 * double(blocks) * 40.0 / t_read_pf * 1e-9 / triad);
    for (auto [name, t] : {std::pair{"spmv scalar (main)", t_scalar}, std::pair{"spmv engine kernels", t_engine}})
        std::printf("%-22s %6.2f GB/s (%.0f%% of triad), %.2f ns/block\n", name, bytes / t * 1e-9,
                    100.0 * bytes / t * 1e-9 / triad, t / double(blocks) * 1e9);
    return 0;
}
