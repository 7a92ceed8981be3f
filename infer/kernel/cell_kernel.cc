#include "sedmon/cell_kernel.h"

#include <atomic>

namespace sed::kernel {

// The two builds (cell_kernel_generic.cc, cell_kernel_avx2.cc) of cell_kernel_impl.h.
#define SED_KERNEL_DECLARE(ns)                                                                 \
  namespace ns {                                                                               \
  size_t StepScratch(const Cell&, int);                                                        \
  void Step(const Cell&, const float*, const float*, int, bool, float*, int64_t, const float*, \
            const float*, float*, float*, float*, const Trace*);                               \
  void Affine(const float*, const float*, int, int, const float*, float*);                     \
  void AffineRows(const float*, const float*, int, int, int, const float*, int64_t, float*,    \
                  int64_t);                                                                    \
  void Activate(bool, float*, int);                                                            \
  }
SED_KERNEL_DECLARE(generic)
#if defined(SED_KERNEL_HAS_AVX2)
SED_KERNEL_DECLARE(avx2)
#endif
#undef SED_KERNEL_DECLARE

namespace {

struct Build {
  const char* name;
  decltype(&generic::Step) step;
  decltype(&generic::Affine) affine;
  decltype(&generic::AffineRows) affine_rows;
  decltype(&generic::Activate) activate;
};

constexpr Build kGeneric{"generic", &generic::Step, &generic::Affine, &generic::AffineRows,
                         &generic::Activate};
#if defined(SED_KERNEL_HAS_AVX2)
constexpr Build kAvx2{"avx2+fma", &avx2::Step, &avx2::Affine, &avx2::AffineRows, &avx2::Activate};
#endif

bool CpuHasAvx2() {
#if defined(SED_KERNEL_HAS_AVX2)
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
  return false;
#endif
}

const Build* Best() {
#if defined(SED_KERNEL_HAS_AVX2)
  if (CpuHasAvx2()) return &kAvx2;
#endif
  return &kGeneric;
}

std::atomic<const Build*>& Current() {
  static std::atomic<const Build*> current{Best()};
  return current;
}

const Build& Use() { return *Current().load(std::memory_order_relaxed); }

}  // namespace

size_t StepScratch(const Cell& cell, int n) { return generic::StepScratch(cell, n); }

void Step(const Cell& cell, const float* w_hh, const float* b_hh, int n, bool first, float* a,
          int64_t lda, const float* h_prev, const float* c_prev, float* h, float* c, float* scratch,
          const Trace* trace) {
  Use().step(cell, w_hh, b_hh, n, first, a, lda, h_prev, c_prev, h, c, scratch, trace);
}

void Affine(const float* w, const float* b, int rows, int cols, const float* x, float* y) {
  Use().affine(w, b, rows, cols, x, y);
}

void AffineRows(const float* w, const float* b, int rows, int cols, int n, const float* x,
                int64_t ldx, float* y, int64_t ldy) {
  Use().affine_rows(w, b, rows, cols, n, x, ldx, y, ldy);
}
void Activate(bool relu, float* y, int n) { Use().activate(relu, y, n); }

Weights::Weights(int rows, int cols)
    : data_(new (kAlign) float[static_cast<size_t>(rows) * cols]()), rows_(rows), cols_(cols) {}

Weights Transposed(const float* w, int rows, int cols) {
  Weights t(cols, rows);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) t.data()[static_cast<size_t>(c) * rows + r] = w[r * cols + c];
  }
  return t;
}

const char* Isa() { return Use().name; }

Status UseIsa(const std::string& name) {
  if (name == "auto") {
    Current().store(Best());
    return Status::Ok();
  }
  if (name == "generic") {
    Current().store(&kGeneric);
    return Status::Ok();
  }
  if (name == "avx2+fma") {
#if defined(SED_KERNEL_HAS_AVX2)
    if (CpuHasAvx2()) {
      Current().store(&kAvx2);
      return Status::Ok();
    }
#endif
    return Status::FailedPrecondition("cell kernel: this CPU or build has no avx2+fma");
  }
  return Status::InvalidArgument("cell kernel: unknown instruction set '" + name +
                                 "' (generic, avx2+fma, auto)");
}

}  // namespace sed::kernel
