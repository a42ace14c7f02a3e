// Multiresolution hash grid and one-blob encodings: fused CPU kernels (OpenMP + SIMD).
//
// Built on first use by slamcore/field/backend_cpp.py through torch.utils.cpp_extension.load.
// Conventions (shared with the torch reference in slamcore/field/hashgrid.py):
//   * inputs u are in the unit cube [0, 1]^3 (the caller normalises and clamps them);
//   * level l has resolution r: pos = u * r, cell i = min(floor(pos), r - 1), frac = pos - i;
//   * corner k of a cell has offsets (k & 1, (k >> 1) & 1, (k >> 2) & 1) along (x, y, z);
//   * dense levels index x + y (r + 1) + z (r + 1)^2, hashed levels
//     (x * 1 ^ y * 2654435761 ^ z * 805459861) & (T - 1) in uint32 arithmetic;
//   * the table is one (rows, F) array, level l starting at row offset[l]; rows * F < 2^31.
// Forward: parallel over blocks of points; inside a block, level by level (the level's table
// stays in cache) with the 8 corners fused and the points vectorised. Backward: parallel over
// levels, so each thread owns its levels' table rows and the scatter needs no atomics; the
// gradient to the points goes to per-thread buffers summed at the end.

#include <torch/extension.h>
#include <ATen/Parallel.h>
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <vector>

#define SC_INLINE inline __attribute__((always_inline))

namespace {

constexpr uint32_t kPrimeY = 2654435761u;
constexpr uint32_t kPrimeZ = 805459861u;
constexpr int kMaxFeatures = 64;
constexpr int64_t kBlock = 2048;

struct Level {
  int32_t res;
  int32_t offset;
  bool dense;
};

std::vector<Level> read_levels(const at::Tensor& levels) {
  TORCH_CHECK(levels.dim() == 2 && levels.size(1) == 3 && levels.scalar_type() == at::kLong,
              "levels must be an int64 (L, 3) tensor of (resolution, offset, dense)");
  auto cpu = levels.contiguous();
  const int64_t* p = cpu.data_ptr<int64_t>();
  std::vector<Level> out(static_cast<size_t>(cpu.size(0)));
  for (size_t l = 0; l < out.size(); ++l) {
    out[l] = Level{static_cast<int32_t>(p[3 * l]), static_cast<int32_t>(p[3 * l + 1]),
                   p[3 * l + 2] != 0};
  }
  return out;
}

// Cell of point u on a level: fractions and the row index of the 8 corners.
template <bool Dense, typename scalar_t>
SC_INLINE void locate(const scalar_t* u, scalar_t res, int32_t rmax, int32_t s1, int32_t s2,
                      int32_t offset, uint32_t mask, int32_t idx[8], scalar_t frac[3]) {
  int32_t c[3];
  for (int d = 0; d < 3; ++d) {
    const scalar_t pos = u[d] * res;
    int32_t i = static_cast<int32_t>(pos);  // pos >= 0, so truncation is floor
    i = i > rmax ? rmax : i;
    c[d] = i;
    frac[d] = pos - static_cast<scalar_t>(i);
  }
  if (Dense) {
    const int32_t base = offset + c[0] + c[1] * s1 + c[2] * s2;
    for (int k = 0; k < 8; ++k) {
      idx[k] = base + (k & 1) + ((k >> 1) & 1) * s1 + ((k >> 2) & 1) * s2;
    }
  } else {
    const uint32_t hx0 = static_cast<uint32_t>(c[0]), hx1 = hx0 + 1u;
    const uint32_t hy0 = static_cast<uint32_t>(c[1]) * kPrimeY, hy1 = hy0 + kPrimeY;
    const uint32_t hz0 = static_cast<uint32_t>(c[2]) * kPrimeZ, hz1 = hz0 + kPrimeZ;
    for (int k = 0; k < 8; ++k) {
      const uint32_t h = ((k & 1) ? hx1 : hx0) ^ (((k >> 1) & 1) ? hy1 : hy0) ^
                         ((k >> 2) ? hz1 : hz0);
      idx[k] = offset + static_cast<int32_t>(h & mask);
    }
  }
}

template <typename scalar_t>
SC_INLINE void corner_weights(const scalar_t frac[3], scalar_t w[8]) {
  const scalar_t x0 = scalar_t(1) - frac[0], y0 = scalar_t(1) - frac[1], z0 = scalar_t(1) - frac[2];
  const scalar_t xy[4] = {x0 * y0, frac[0] * y0, x0 * frac[1], frac[0] * frac[1]};
  for (int k = 0; k < 4; ++k) {
    w[k] = xy[k] * z0;
    w[k + 4] = xy[k] * frac[2];
  }
}

// d(sum_k w_k dot_k)/d(frac) for trilinear weights.
template <typename scalar_t>
SC_INLINE void frac_gradient(const scalar_t frac[3], const scalar_t dot[8], scalar_t g[3]) {
  const scalar_t fx = frac[0], fy = frac[1], fz = frac[2];
  const scalar_t x0 = scalar_t(1) - fx, y0 = scalar_t(1) - fy, z0 = scalar_t(1) - fz;
  // Differences along each axis between the two faces of the cell.
  const scalar_t dx[4] = {dot[1] - dot[0], dot[3] - dot[2], dot[5] - dot[4], dot[7] - dot[6]};
  const scalar_t dy[4] = {dot[2] - dot[0], dot[3] - dot[1], dot[6] - dot[4], dot[7] - dot[5]};
  const scalar_t dz[4] = {dot[4] - dot[0], dot[5] - dot[1], dot[6] - dot[2], dot[7] - dot[3]};
  g[0] = (dx[0] * y0 + dx[1] * fy) * z0 + (dx[2] * y0 + dx[3] * fy) * fz;
  g[1] = (dy[0] * x0 + dy[1] * fx) * z0 + (dy[2] * x0 + dy[3] * fx) * fz;
  g[2] = (dz[0] * x0 + dz[1] * fx) * y0 + (dz[2] * x0 + dz[3] * fx) * fy;
}

struct LevelGeom {
  int32_t rmax, s1, s2;
};

SC_INLINE LevelGeom geometry(const Level& lv) {
  return LevelGeom{lv.res - 1, lv.res + 1, (lv.res + 1) * (lv.res + 1)};
}

template <bool Dense, typename scalar_t, int FT>
void forward_level(const scalar_t* u, const scalar_t* table, scalar_t* out, int64_t n0,
                   int64_t n1, const Level& lv, int64_t stride, uint32_t mask, int f_rt) {
  const int F = FT > 0 ? FT : f_rt;
  const LevelGeom geo = geometry(lv);
  const scalar_t res = static_cast<scalar_t>(lv.res);
#pragma omp simd
  for (int64_t n = n0; n < n1; ++n) {
    int32_t idx[8];
    scalar_t frac[3], w[8];
    locate<Dense>(u + 3 * n, res, geo.rmax, geo.s1, geo.s2, lv.offset, mask, idx, frac);
    corner_weights(frac, w);
    for (int f = 0; f < F; ++f) {
      scalar_t acc = scalar_t(0);
      for (int k = 0; k < 8; ++k) acc += w[k] * table[idx[k] * F + f];
      out[n * stride + f] = acc;
    }
  }
}

template <typename scalar_t, int FT>
void forward_kernel(const scalar_t* u, const scalar_t* table, scalar_t* out, int64_t n_points,
                    const std::vector<Level>& levels, uint32_t mask, int f_rt) {
  const int F = FT > 0 ? FT : f_rt;
  const int64_t L = static_cast<int64_t>(levels.size());
  const int64_t n_blocks = (n_points + kBlock - 1) / kBlock;
#pragma omp parallel for schedule(static) num_threads(at::get_num_threads())
  for (int64_t b = 0; b < n_blocks; ++b) {
    const int64_t n0 = b * kBlock, n1 = std::min(n_points, n0 + kBlock);
    for (int64_t l = 0; l < L; ++l) {
      scalar_t* o = out + l * F;
      if (levels[l].dense) {
        forward_level<true, scalar_t, FT>(u, table, o, n0, n1, levels[l], L * F, mask, F);
      } else {
        forward_level<false, scalar_t, FT>(u, table, o, n0, n1, levels[l], L * F, mask, F);
      }
    }
  }
}

// One level, points [n0, n1): corner rows and weights into idx/w (for the scatter), and the
// gradient to the points added to gu (if given).
template <bool Dense, typename scalar_t, int FT>
void backward_locate(const scalar_t* g, const scalar_t* u, const scalar_t* table, int64_t n0,
                     int64_t n1, const Level& lv, int64_t stride, uint32_t mask, int f_rt,
                     int32_t* idx_out, scalar_t* w_out, scalar_t* gu) {
  const int F = FT > 0 ? FT : f_rt;
  const LevelGeom geo = geometry(lv);
  const scalar_t res = static_cast<scalar_t>(lv.res);
#pragma omp simd
  for (int64_t n = n0; n < n1; ++n) {
    int32_t idx[8];
    scalar_t frac[3], w[8];
    locate<Dense>(u + 3 * n, res, geo.rmax, geo.s1, geo.s2, lv.offset, mask, idx, frac);
    corner_weights(frac, w);
    const int64_t j = n - n0;
    for (int k = 0; k < 8; ++k) {
      idx_out[8 * j + k] = idx[k];
      w_out[8 * j + k] = w[k];
    }
    if (gu) {
      scalar_t dot[8];
      for (int k = 0; k < 8; ++k) {
        scalar_t s = scalar_t(0);
        for (int f = 0; f < F; ++f) s += g[n * stride + f] * table[idx[k] * F + f];
        dot[k] = s;
      }
      scalar_t gf[3];
      frac_gradient(frac, dot, gf);
      for (int d = 0; d < 3; ++d) gu[3 * n + d] += res * gf[d];
    }
  }
}

template <typename scalar_t, int FT>
void backward_scatter(const scalar_t* g, int64_t n0, int64_t n1, int64_t stride, int f_rt,
                      const int32_t* idx, const scalar_t* w, scalar_t* grad_table) {
  const int F = FT > 0 ? FT : f_rt;
  for (int64_t n = n0; n < n1; ++n) {
    const int64_t j = n - n0;
    for (int k = 0; k < 8; ++k) {
      scalar_t* row = grad_table + static_cast<int64_t>(idx[8 * j + k]) * F;
      const scalar_t wk = w[8 * j + k];
      for (int f = 0; f < F; ++f) row[f] += wk * g[n * stride + f];
    }
  }
}

template <typename scalar_t, int FT>
void backward_kernel(const scalar_t* grad_out, const scalar_t* u, const scalar_t* table,
                     scalar_t* grad_table, scalar_t* grad_u, int64_t n_points,
                     const std::vector<Level>& levels, uint32_t mask, int f_rt) {
  const int F = FT > 0 ? FT : f_rt;
  const int64_t L = static_cast<int64_t>(levels.size());
  const int nt = static_cast<int>(std::max<int64_t>(1, std::min<int64_t>(at::get_num_threads(), L)));
  const size_t per_thread = static_cast<size_t>(n_points) * 3;
  std::vector<scalar_t> buffers(grad_u && nt > 1 ? nt * per_thread : 0, scalar_t(0));
  if (grad_u && nt == 1) std::fill(grad_u, grad_u + per_thread, scalar_t(0));
#pragma omp parallel num_threads(nt)
  {
    scalar_t* mine = !grad_u ? nullptr
                     : nt == 1 ? grad_u
                               : buffers.data() + omp_get_thread_num() * per_thread;
    std::vector<int32_t> idx(8 * kBlock);
    std::vector<scalar_t> w(8 * kBlock);
#pragma omp for schedule(dynamic, 1)
    for (int64_t l = 0; l < L; ++l) {
      const scalar_t* g = grad_out + l * F;
      for (int64_t n0 = 0; n0 < n_points; n0 += kBlock) {
        const int64_t n1 = std::min(n_points, n0 + kBlock);
        if (levels[l].dense) {
          backward_locate<true, scalar_t, FT>(g, u, table, n0, n1, levels[l], L * F, mask, F,
                                              idx.data(), w.data(), mine);
        } else {
          backward_locate<false, scalar_t, FT>(g, u, table, n0, n1, levels[l], L * F, mask, F,
                                               idx.data(), w.data(), mine);
        }
        if (grad_table) {
          backward_scatter<scalar_t, FT>(g, n0, n1, L * F, F, idx.data(), w.data(), grad_table);
        }
      }
    }
  }
  if (grad_u && nt > 1) {
    const int64_t total = static_cast<int64_t>(per_thread);
#pragma omp parallel for schedule(static) num_threads(nt)
    for (int64_t i = 0; i < total; ++i) {
      scalar_t s = scalar_t(0);
      for (int t = 0; t < nt; ++t) s += buffers[t * per_thread + i];
      grad_u[i] = s;
    }
  }
}

void check_inputs(const at::Tensor& u, const at::Tensor& table) {
  TORCH_CHECK(u.device().is_cpu() && table.device().is_cpu(), "hashgrid cpp backend is CPU-only");
  TORCH_CHECK(u.dim() == 2 && u.size(1) == 3, "points must be (N, 3)");
  TORCH_CHECK(table.dim() == 2 && table.size(1) <= kMaxFeatures, "table must be (rows, F<=64)");
  TORCH_CHECK(table.numel() < (int64_t(1) << 31), "table must have fewer than 2^31 entries");
  TORCH_CHECK(u.scalar_type() == table.scalar_type(), "points and table must share a dtype");
  TORCH_CHECK(u.is_contiguous() && table.is_contiguous(), "inputs must be contiguous");
}

template <typename Fn>
void dispatch_features(int F, Fn&& fn) {
  switch (F) {
    case 1: fn(std::integral_constant<int, 1>{}); break;
    case 2: fn(std::integral_constant<int, 2>{}); break;
    case 4: fn(std::integral_constant<int, 4>{}); break;
    case 8: fn(std::integral_constant<int, 8>{}); break;
    default: fn(std::integral_constant<int, 0>{}); break;
  }
}

// ---- one-blob: bin k of coordinate x holds C(k+1) - C(k), C(j) = Q(j - x B) the CDF of the
// quartic kernel (radius one bin) at the bin edge j / B, with C(0) = 0 and C(B) = 1.

template <typename scalar_t>
SC_INLINE scalar_t quartic_cdf(scalar_t t) {
  t = t < scalar_t(-1) ? scalar_t(-1) : (t > scalar_t(1) ? scalar_t(1) : t);
  const scalar_t t2 = t * t;
  return scalar_t(0.5) + t * scalar_t(15.0 / 16.0) *
                             (scalar_t(1) - t2 * scalar_t(2.0 / 3.0) + t2 * t2 * scalar_t(0.2));
}

template <typename scalar_t>
SC_INLINE scalar_t quartic_pdf(scalar_t t) {
  scalar_t a = scalar_t(1) - t * t;
  a = a > scalar_t(0) ? a : scalar_t(0);
  return scalar_t(15.0 / 16.0) * a * a;
}

template <typename scalar_t>
void oneblob_forward_kernel(const scalar_t* u, scalar_t* out, int64_t count, int64_t bins) {
  const scalar_t b = static_cast<scalar_t>(bins);
#pragma omp parallel for schedule(static) num_threads(at::get_num_threads())
  for (int64_t i = 0; i < count; ++i) {
    const scalar_t xb = u[i] * b;
    scalar_t* o = out + i * bins;
    scalar_t left = scalar_t(0);
#pragma omp simd
    for (int64_t k = 0; k < bins - 1; ++k) {
      o[k] = quartic_cdf(static_cast<scalar_t>(k + 1) - xb);
    }
    for (int64_t k = 0; k < bins - 1; ++k) {
      const scalar_t right = o[k];
      o[k] = right - left;
      left = right;
    }
    o[bins - 1] = scalar_t(1) - left;
  }
}

template <typename scalar_t>
void oneblob_backward_kernel(const scalar_t* g, const scalar_t* u, scalar_t* gu, int64_t count,
                             int64_t bins) {
  const scalar_t b = static_cast<scalar_t>(bins);
#pragma omp parallel for schedule(static) num_threads(at::get_num_threads())
  for (int64_t i = 0; i < count; ++i) {
    const scalar_t xb = u[i] * b;
    const scalar_t* gi = g + i * bins;
    scalar_t acc = scalar_t(0);
    // d value_k / dx = -B (pdf at edge k+1 - pdf at edge k), interior edges only:
    // edge j (1..B-1) contributes -B pdf(j - xB) (g[j-1] - g[j]).
#pragma omp simd reduction(+ : acc)
    for (int64_t j = 1; j < bins; ++j) {
      acc += quartic_pdf(static_cast<scalar_t>(j) - xb) * (gi[j] - gi[j - 1]);
    }
    gu[i] = acc * b;
  }
}


}  // namespace

at::Tensor oneblob_forward(const at::Tensor& u, int64_t bins) {
  TORCH_CHECK(u.device().is_cpu() && u.is_contiguous() && u.dim() == 2 && bins > 0,
              "one-blob: contiguous CPU (N, D) input and bins > 0");
  auto out = at::empty({u.size(0), u.size(1) * bins}, u.options());
  AT_DISPATCH_FLOATING_TYPES(u.scalar_type(), "oneblob_forward", [&] {
    oneblob_forward_kernel<scalar_t>(u.data_ptr<scalar_t>(), out.data_ptr<scalar_t>(), u.numel(),
                                     bins);
  });
  return out;
}

at::Tensor oneblob_backward(const at::Tensor& grad_out, const at::Tensor& u, int64_t bins) {
  TORCH_CHECK(u.device().is_cpu() && u.is_contiguous() && u.dim() == 2 && bins > 0,
              "one-blob: contiguous CPU (N, D) input and bins > 0");
  auto g = grad_out.contiguous().to(u.scalar_type());
  TORCH_CHECK(g.numel() == u.numel() * bins, "one-blob: grad_out must be (N, D * bins)");
  auto gu = at::empty_like(u);
  AT_DISPATCH_FLOATING_TYPES(u.scalar_type(), "oneblob_backward", [&] {
    oneblob_backward_kernel<scalar_t>(g.data_ptr<scalar_t>(), u.data_ptr<scalar_t>(),
                                      gu.data_ptr<scalar_t>(), u.numel(), bins);
  });
  return gu;
}

at::Tensor hashgrid_forward(const at::Tensor& u, const at::Tensor& table, const at::Tensor& levels,
                            int64_t mask) {
  check_inputs(u, table);
  const auto lv = read_levels(levels);
  const int F = static_cast<int>(table.size(1));
  auto out = at::empty({u.size(0), static_cast<int64_t>(lv.size()) * F}, table.options());
  AT_DISPATCH_FLOATING_TYPES(table.scalar_type(), "hashgrid_forward", [&] {
    dispatch_features(F, [&](auto ft) {
      forward_kernel<scalar_t, decltype(ft)::value>(
          u.data_ptr<scalar_t>(), table.data_ptr<scalar_t>(), out.data_ptr<scalar_t>(), u.size(0),
          lv, static_cast<uint32_t>(mask), F);
    });
  });
  return out;
}

std::vector<at::Tensor> hashgrid_backward(const at::Tensor& grad_out, const at::Tensor& u,
                                          const at::Tensor& table, const at::Tensor& levels,
                                          int64_t mask, bool need_table, bool need_points) {
  check_inputs(u, table);
  const auto lv = read_levels(levels);
  const int F = static_cast<int>(table.size(1));
  auto g = grad_out.contiguous().to(table.scalar_type());
  TORCH_CHECK(g.size(0) == u.size(0) && g.size(1) == static_cast<int64_t>(lv.size()) * F,
              "grad_out must be (N, L*F)");
  at::Tensor grad_table = need_table ? at::zeros_like(table) : at::Tensor();
  at::Tensor grad_u = need_points ? at::empty_like(u) : at::Tensor();
  AT_DISPATCH_FLOATING_TYPES(table.scalar_type(), "hashgrid_backward", [&] {
    dispatch_features(F, [&](auto ft) {
      backward_kernel<scalar_t, decltype(ft)::value>(
          g.data_ptr<scalar_t>(), u.data_ptr<scalar_t>(), table.data_ptr<scalar_t>(),
          need_table ? grad_table.data_ptr<scalar_t>() : nullptr,
          need_points ? grad_u.data_ptr<scalar_t>() : nullptr, u.size(0), lv,
          static_cast<uint32_t>(mask), F);
    });
  });
  return {grad_table, grad_u};
}

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("forward", &hashgrid_forward, "hash grid forward (points (N,3) in [0,1]) -> (N, L*F)");
  m.def("backward", &hashgrid_backward,
        "hash grid backward -> [grad_table or None, grad_points or None]");
  m.def("oneblob_forward", &oneblob_forward, "one-blob (N, D) in [0,1] -> (N, D*bins)");
  m.def("oneblob_backward", &oneblob_backward, "one-blob gradient to the inputs -> (N, D)");
}
