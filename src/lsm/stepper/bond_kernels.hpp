#pragma once
// The bond loop's first pass (stepper/forces.cpp): length, force on i and energy of a run of
// bonds, each bond independent of the others. Kernels of several widths, chosen at run time on the
// CPU: plain scalar code, SSE2 (2 bonds at a time, every x86-64), AVX2 (4) and AVX-512 (8). Each
// lane does the scalar code's operations in the same order with no fused multiply-add (the file is
// compiled with -ffp-contract=off), and IEEE add, multiply, divide and sqrt round the same in any
// width, so every kernel gives the same bits.
#include <cstddef>
#include <cstdint>

#include "lsm/core/particles.hpp"

namespace lsm {

// The arrays a bond kernel reads. r0 and k are read from slot 0 when their mask is 0 (every bond
// has the same), as r0[q & r0_mask] and stiffness[k_class[q & k_mask]].
struct BondRun {
  const double* x;
  const double* y;
  const Index* i;
  const Index* j;
  const std::int8_t* image_x;
  const std::int8_t* image_y;
  const std::uint16_t* k_class;
  const double* stiffness;
  const double* r0;
  std::size_t r0_mask, k_mask;
  double lx, ly;
};

// Bonds [q0, q0 + len), len <= 256: into r[t], fx[t], fy[t] (t = q - q0) the length, the force on
// i (bond_force_factor times x_j - x_i), and, when u is not null, the energy (bond_energy).
using BondKernelFn = void (*)(const BondRun& b, std::size_t q0, std::size_t len, double* r,
                              double* fx, double* fy, double* u);

enum class BondKernel { scalar, sse2, avx2, avx512 };

const char* bond_kernel_name(BondKernel k);
bool bond_kernel_supported(BondKernel k);  // compiled in, and this CPU (and OS) runs it
// The kernel in use: the widest this CPU runs, unless the environment's LSM_SIMD names one
// (scalar, sse2, avx2, avx512 or auto; another name, or one this CPU lacks, is an error).
BondKernel bond_kernel();
// Chooses the kernel for the following force passes (tests, benchmarks); throws if unsupported.
void set_bond_kernel(BondKernel k);
BondKernelFn bond_kernel_function();

}  // namespace lsm
