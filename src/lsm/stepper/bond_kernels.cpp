#include "lsm/stepper/bond_kernels.hpp"

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define LSM_X86_KERNELS 1
#endif

#include "lsm/physics/interactions.hpp"

namespace lsm {
namespace {

// One bond in plain code: the reference every lane of the wide kernels follows, op for op.
inline void one_bond(const BondRun& b, std::size_t q, std::size_t t, double* rb, double* fbx,
                     double* fby, double* ub) {
  const Index i = b.i[q], j = b.j[q];
  const double dx = b.x[j] - b.x[i] + b.image_x[q] * b.lx;
  const double dy = b.y[j] - b.y[i] + b.image_y[q] * b.ly;
  const double r = std::sqrt(dx * dx + dy * dy);
  const double k = b.stiffness[b.k_class[q & b.k_mask]], r0 = b.r0[q & b.r0_mask];
  const double s = bond_force_factor(k, r0, r);
  rb[t] = r;
  fbx[t] = s * dx;
  fby[t] = s * dy;
  if (ub) ub[t] = bond_energy(k, r0, r);
}

void run_scalar(const BondRun& b, std::size_t q0, std::size_t len, double* rb, double* fbx,
                double* fby, double* ub) {
  for (std::size_t t = 0; t < len; ++t) one_bond(b, q0 + t, t, rb, fbx, fby, ub);
}

#if defined(LSM_X86_KERNELS)
// GCC 12's AVX2 and AVX-512 headers start conversions from a self-initialised
// "undefined" register, which -Wmaybe-uninitialized reports.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
// Two bonds a time (SSE2 is in every x86-64).
void run_sse2(const BondRun& b, std::size_t q0, std::size_t len, double* rb, double* fbx,
              double* fby, double* ub) {
  const double* x = b.x;
  const double* y = b.y;
  const __m128d vlx = _mm_set1_pd(b.lx), vly = _mm_set1_pd(b.ly), half = _mm_set1_pd(0.5);
  const std::size_t rm = b.r0_mask, km = b.k_mask;
  std::size_t t = 0;
  for (; t + 2 <= len; t += 2) {
    const std::size_t q = q0 + t;
    const Index i0 = b.i[q], j0 = b.j[q], i1 = b.i[q + 1], j1 = b.j[q + 1];
    const __m128d ix = _mm_set_pd(b.image_x[q + 1], b.image_x[q]);
    const __m128d iy = _mm_set_pd(b.image_y[q + 1], b.image_y[q]);
    const __m128d dx = _mm_add_pd(_mm_sub_pd(_mm_set_pd(x[j1], x[j0]), _mm_set_pd(x[i1], x[i0])),
                                  _mm_mul_pd(ix, vlx));
    const __m128d dy = _mm_add_pd(_mm_sub_pd(_mm_set_pd(y[j1], y[j0]), _mm_set_pd(y[i1], y[i0])),
                                  _mm_mul_pd(iy, vly));
    const __m128d r = _mm_sqrt_pd(_mm_add_pd(_mm_mul_pd(dx, dx), _mm_mul_pd(dy, dy)));
    const __m128d k = _mm_set_pd(b.stiffness[b.k_class[(q + 1) & km]], b.stiffness[b.k_class[q & km]]);
    const __m128d r0 = rm ? _mm_loadu_pd(b.r0 + q) : _mm_set1_pd(b.r0[0]);
    const __m128d e = _mm_sub_pd(r, r0);
    const __m128d s = _mm_div_pd(_mm_mul_pd(k, e), r);  // bond_force_factor: k (r - r0) / r
    _mm_storeu_pd(rb + t, r);
    _mm_storeu_pd(fbx + t, _mm_mul_pd(s, dx));
    _mm_storeu_pd(fby + t, _mm_mul_pd(s, dy));
    if (ub) _mm_storeu_pd(ub + t, _mm_mul_pd(_mm_mul_pd(_mm_mul_pd(half, k), e), e));  // bond_energy
  }
  for (; t < len; ++t) one_bond(b, q0 + t, t, rb, fbx, fby, ub);
}

// Four bonds a time: the particles' coordinates loaded one by one into the lanes (on this machine's
// Zen 5 that is faster than the gather instructions: with them AVX2 was slower than SSE2), the
// images widened from bytes.
__attribute__((target("avx2"))) void run_avx2(const BondRun& b, std::size_t q0, std::size_t len,
                                              double* rb, double* fbx, double* fby, double* ub) {
  const __m256d vlx = _mm256_set1_pd(b.lx), vly = _mm256_set1_pd(b.ly), half = _mm256_set1_pd(0.5);
  const __m256d r0_same = _mm256_set1_pd(b.r0[0]), k_same = _mm256_set1_pd(b.stiffness[b.k_class[0]]);
  const std::size_t rm = b.r0_mask, km = b.k_mask;
  std::size_t t = 0;
  for (; t + 4 <= len; t += 4) {
    const std::size_t q = q0 + t;
    std::int32_t imx4, imy4;
    std::memcpy(&imx4, b.image_x + q, 4);
    std::memcpy(&imy4, b.image_y + q, 4);
    const __m256d ix = _mm256_cvtepi32_pd(_mm_cvtepi8_epi32(_mm_cvtsi32_si128(imx4)));
    const __m256d iy = _mm256_cvtepi32_pd(_mm_cvtepi8_epi32(_mm_cvtsi32_si128(imy4)));
    const Index* bi = b.i + q;
    const Index* bj = b.j + q;
    const double* x = b.x;
    const double* y = b.y;
#define load4(a, ix4) _mm256_set_pd(a[ix4[3]], a[ix4[2]], a[ix4[1]], a[ix4[0]])
    const __m256d dx = _mm256_add_pd(_mm256_sub_pd(load4(x, bj), load4(x, bi)), _mm256_mul_pd(ix, vlx));
    const __m256d dy = _mm256_add_pd(_mm256_sub_pd(load4(y, bj), load4(y, bi)), _mm256_mul_pd(iy, vly));
#undef load4
    const __m256d r = _mm256_sqrt_pd(_mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)));
    const __m256d k = km ? _mm256_set_pd(b.stiffness[b.k_class[q + 3]], b.stiffness[b.k_class[q + 2]],
                                         b.stiffness[b.k_class[q + 1]], b.stiffness[b.k_class[q]])
                         : k_same;
    const __m256d r0 = rm ? _mm256_loadu_pd(b.r0 + q) : r0_same;
    const __m256d e = _mm256_sub_pd(r, r0);
    const __m256d s = _mm256_div_pd(_mm256_mul_pd(k, e), r);
    _mm256_storeu_pd(rb + t, r);
    _mm256_storeu_pd(fbx + t, _mm256_mul_pd(s, dx));
    _mm256_storeu_pd(fby + t, _mm256_mul_pd(s, dy));
    if (ub) _mm256_storeu_pd(ub + t, _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(half, k), e), e));
  }
  for (; t < len; ++t) one_bond(b, q0 + t, t, rb, fbx, fby, ub);
}

// Eight bonds a time (on this project's machine, an AMD Zen 5, the divide and sqrt unit does a
// 512-bit operation in the time of a 128-bit one: the bond loop's limit).
__attribute__((target("avx512f"))) void run_avx512(const BondRun& b, std::size_t q0, std::size_t len,
                                                   double* rb, double* fbx, double* fby, double* ub) {
  const __m512d vlx = _mm512_set1_pd(b.lx), vly = _mm512_set1_pd(b.ly), half = _mm512_set1_pd(0.5);
  const __m512d r0_same = _mm512_set1_pd(b.r0[0]), k_same = _mm512_set1_pd(b.stiffness[b.k_class[0]]);
  const std::size_t rm = b.r0_mask, km = b.k_mask;
  std::size_t t = 0;
  for (; t + 8 <= len; t += 8) {
    const std::size_t q = q0 + t;
    const __m512d ix = _mm512_cvtepi32_pd(_mm256_cvtepi8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(b.image_x + q))));
    const __m512d iy = _mm512_cvtepi32_pd(_mm256_cvtepi8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(b.image_y + q))));
    const Index* bi = b.i + q;
    const Index* bj = b.j + q;
    const double* x = b.x;
    const double* y = b.y;
#define load8(a, ix8) _mm512_set_pd(a[ix8[7]], a[ix8[6]], a[ix8[5]], a[ix8[4]], a[ix8[3]], a[ix8[2]], a[ix8[1]], a[ix8[0]])
    const __m512d dx = _mm512_add_pd(_mm512_sub_pd(load8(x, bj), load8(x, bi)), _mm512_mul_pd(ix, vlx));
    const __m512d dy = _mm512_add_pd(_mm512_sub_pd(load8(y, bj), load8(y, bi)), _mm512_mul_pd(iy, vly));
#undef load8
    const __m512d r = _mm512_sqrt_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)));
    __m512d k = k_same;
    if (km) {
      alignas(64) double kv[8];
      for (int l = 0; l < 8; ++l) kv[l] = b.stiffness[b.k_class[q + l]];
      k = _mm512_load_pd(kv);
    }
    const __m512d r0 = rm ? _mm512_loadu_pd(b.r0 + q) : r0_same;
    const __m512d e = _mm512_sub_pd(r, r0);
    const __m512d s = _mm512_div_pd(_mm512_mul_pd(k, e), r);
    _mm512_storeu_pd(rb + t, r);
    _mm512_storeu_pd(fbx + t, _mm512_mul_pd(s, dx));
    _mm512_storeu_pd(fby + t, _mm512_mul_pd(s, dy));
    if (ub) _mm512_storeu_pd(ub + t, _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(half, k), e), e));
  }
  for (; t < len; ++t) one_bond(b, q0 + t, t, rb, fbx, fby, ub);
}
#pragma GCC diagnostic pop
#endif

BondKernel widest_supported() {
  for (const BondKernel k : {BondKernel::avx512, BondKernel::avx2, BondKernel::sse2})
    if (bond_kernel_supported(k)) return k;
  return BondKernel::scalar;
}

BondKernel from_environment() {
  const char* s = std::getenv("LSM_SIMD");
  if (!s || !*s || std::strcmp(s, "auto") == 0) return widest_supported();
  for (const BondKernel k : {BondKernel::scalar, BondKernel::sse2, BondKernel::avx2, BondKernel::avx512})
    if (std::strcmp(s, bond_kernel_name(k)) == 0) {
      if (!bond_kernel_supported(k))
        throw std::invalid_argument(std::string("LSM_SIMD=") + s + ": this CPU or build has no " + s);
      return k;
    }
  throw std::invalid_argument(std::string("LSM_SIMD=") + s + ": expected scalar, sse2, avx2, avx512 or auto");
}

struct Choice {
  BondKernel kind;
  BondKernelFn fn;
};
BondKernelFn function_of(BondKernel k) {
#if defined(LSM_X86_KERNELS)
  switch (k) {
    case BondKernel::sse2: return run_sse2;
    case BondKernel::avx2: return run_avx2;
    case BondKernel::avx512: return run_avx512;
    case BondKernel::scalar: break;
  }
#else
  (void)k;
#endif
  return run_scalar;
}
Choice& choice() {
  static Choice c = [] {
    const BondKernel k = from_environment();
    return Choice{k, function_of(k)};
  }();
  return c;
}

}  // namespace

const char* bond_kernel_name(BondKernel k) {
  switch (k) {
    case BondKernel::scalar: return "scalar";
    case BondKernel::sse2: return "sse2";
    case BondKernel::avx2: return "avx2";
    case BondKernel::avx512: return "avx512";
  }
  return "?";
}

bool bond_kernel_supported(BondKernel k) {
  switch (k) {
    case BondKernel::scalar: return true;
#if defined(LSM_X86_KERNELS)
    case BondKernel::sse2: return true;
    // (libgcc's check includes the OS saving the wide registers, XGETBV)
    case BondKernel::avx2: return __builtin_cpu_supports("avx2");
    case BondKernel::avx512: return __builtin_cpu_supports("avx512f");
#else
    default: return false;
#endif
  }
  return false;
}

BondKernel bond_kernel() { return choice().kind; }

void set_bond_kernel(BondKernel k) {
  if (!bond_kernel_supported(k))
    throw std::invalid_argument(std::string("bond kernel ") + bond_kernel_name(k) + " is not supported here");
  choice() = Choice{k, function_of(k)};
}

BondKernelFn bond_kernel_function() { return choice().fn; }

}  // namespace lsm
