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
// Forward: parallel over super-blocks of points; inside one, level by level (the level's table
// stays in cache), with the 8 corners fused and the cell search vectorised over points.
// Backward: parallel over levels, so each thread owns its levels' table rows and the scatter
// needs no atomics; the gradient to the points goes to per-thread buffers summed at the end.

#include <torch/extension.h>
#include <ATen/Parallel.h>
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <memory>
#include <vector>

#define SC_INLINE inline __attribute__((always_inline))

namespace {

constexpr uint32_t kPrimeY = 2654435761u;
constexpr uint32_t kPrimeZ = 805459861u;
constexpr int kMaxFeatures = 64;
constexpr int64_t kBlock = 256;        // points located together (SIMD)
constexpr int64_t kSuperBlock = 32768;  // points encoded level by level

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

// Scratch of one block of points on one level: corner rows, trilinear weights, fractions.
template <typename scalar_t>
struct BlockScratch {
  alignas(64) int32_t idx[8][kBlock];
  alignas(64) scalar_t w[8][kBlock];
  alignas(64) scalar_t frac[3][kBlock];
};

// Locate points [0, nb) of a block (coordinates as separate x, y, z arrays) on one level:
// cells, fractions, corner weights and corner rows. Vectorised over the points.
template <bool Dense, typename scalar_t>
void locate_block(const scalar_t* ux, const scalar_t* uy, const scalar_t* uz, int64_t nb,
                  const Level& lv, uint32_t mask, BlockScratch<scalar_t>& s) {
  const scalar_t res = static_cast<scalar_t>(lv.res);
  const int32_t rmax = lv.res - 1, s1 = lv.res + 1, s2 = s1 * s1, off = lv.offset;
#pragma omp simd
  for (int64_t j = 0; j < nb; ++j) {
    const scalar_t px = ux[j] * res, py = uy[j] * res, pz = uz[j] * res;
    // pos >= 0 (inputs are clamped to the unit cube), so truncation is floor.
    const int32_t ix = std::min(static_cast<int32_t>(px), rmax);
    const int32_t iy = std::min(static_cast<int32_t>(py), rmax);
    const int32_t iz = std::min(static_cast<int32_t>(pz), rmax);
    const scalar_t fx = px - static_cast<scalar_t>(ix), fy = py - static_cast<scalar_t>(iy),
                   fz = pz - static_cast<scalar_t>(iz);
    s.frac[0][j] = fx;
    s.frac[1][j] = fy;
    s.frac[2][j] = fz;
    const scalar_t x0 = scalar_t(1) - fx, y0 = scalar_t(1) - fy, z0 = scalar_t(1) - fz;
    const scalar_t a = x0 * y0, b = fx * y0, c = x0 * fy, d = fx * fy;
    s.w[0][j] = a * z0;
    s.w[1][j] = b * z0;
    s.w[2][j] = c * z0;
    s.w[3][j] = d * z0;
    s.w[4][j] = a * fz;
    s.w[5][j] = b * fz;
    s.w[6][j] = c * fz;
    s.w[7][j] = d * fz;
    if (Dense) {
      const int32_t base = off + ix + iy * s1 + iz * s2;
      for (int k = 0; k < 8; ++k) {
        s.idx[k][j] = base + (k & 1) + ((k >> 1) & 1) * s1 + ((k >> 2) & 1) * s2;
      }
    } else {
      const uint32_t hx0 = static_cast<uint32_t>(ix), hx1 = hx0 + 1u;
      const uint32_t hy0 = static_cast<uint32_t>(iy) * kPrimeY, hy1 = hy0 + kPrimeY;
      const uint32_t hz0 = static_cast<uint32_t>(iz) * kPrimeZ, hz1 = hz0 + kPrimeZ;
      for (int k = 0; k < 8; ++k) {
        const uint32_t h = ((k & 1) ? hx1 : hx0) ^ (((k >> 1) & 1) ? hy1 : hy0) ^
                           ((k >> 2) ? hz1 : hz0);
        s.idx[k][j] = off + static_cast<int32_t>(h & mask);
      }
    }
  }
}

template <typename scalar_t>
void locate_any(const scalar_t* ux, const scalar_t* uy, const scalar_t* uz, int64_t nb,
                const Level& lv, uint32_t mask, BlockScratch<scalar_t>& s) {
  if (lv.dense) {
    locate_block<true>(ux, uy, uz, nb, lv, mask, s);
  } else {
    locate_block<false>(ux, uy, uz, nb, lv, mask, s);
  }
}

// Points [n0, n1) of u (N, 3) as three coordinate arrays xs, ys, zs of length n1 - n0.
template <typename scalar_t>
void split_coordinates(const scalar_t* u, int64_t n0, int64_t n1, scalar_t* xs, scalar_t* ys,
                       scalar_t* zs) {
  for (int64_t n = n0; n < n1; ++n) {
    xs[n - n0] = u[3 * n];
    ys[n - n0] = u[3 * n + 1];
    zs[n - n0] = u[3 * n + 2];
  }
}

// Forward: parallel over super-blocks of points; inside one, level by level (so the level's
// table stays in cache), blocks of kBlock points located with SIMD, then the corners gathered.
template <typename scalar_t, int FT>
void forward_kernel(const scalar_t* u, const scalar_t* table, scalar_t* out, int64_t stride,
                    int64_t n_points, const std::vector<Level>& levels, uint32_t mask, int f_rt) {
  const int F = FT > 0 ? FT : f_rt;
  const int64_t L = static_cast<int64_t>(levels.size());
  const int nt = at::get_num_threads();
  const int64_t per = std::max<int64_t>(1, (n_points + nt - 1) / nt);
  const int64_t super = std::min<int64_t>(kSuperBlock, (per + kBlock - 1) / kBlock * kBlock);
  const int64_t n_super = (n_points + super - 1) / super;
#pragma omp parallel num_threads(nt)
  {
    std::vector<scalar_t> coords(3 * super);
    auto scratch = std::make_unique<BlockScratch<scalar_t>>();
    BlockScratch<scalar_t>& s = *scratch;
#pragma omp for schedule(static)
    for (int64_t sb = 0; sb < n_super; ++sb) {
      const int64_t s0 = sb * super, s1 = std::min(n_points, s0 + super);
      scalar_t *xs = coords.data(), *ys = xs + super, *zs = ys + super;
      split_coordinates(u, s0, s1, xs, ys, zs);
      for (int64_t l = 0; l < L; ++l) {
        for (int64_t b0 = s0; b0 < s1; b0 += kBlock) {
          const int64_t nb = std::min(kBlock, s1 - b0);
          locate_any(xs + (b0 - s0), ys + (b0 - s0), zs + (b0 - s0), nb, levels[l], mask, s);
          scalar_t* o = out + b0 * stride + l * F;
          for (int64_t j = 0; j < nb; ++j) {
            scalar_t acc[FT > 0 ? FT : kMaxFeatures] = {};
            for (int k = 0; k < 8; ++k) {
              const scalar_t* row = table + static_cast<int64_t>(s.idx[k][j]) * F;
              const scalar_t wk = s.w[k][j];
              for (int f = 0; f < F; ++f) acc[f] += wk * row[f];
            }
            for (int f = 0; f < F; ++f) o[j * stride + f] = acc[f];
          }
        }
      }
    }
  }
}

// Gradient to the points of one block on one level, added to gx, gy, gz.
template <typename scalar_t, int FT>
void block_points_gradient(const scalar_t* table, const scalar_t* gb, int64_t nb, int F,
                           scalar_t res, const BlockScratch<scalar_t>& s, scalar_t* dot,
                           scalar_t* gx, scalar_t* gy, scalar_t* gz) {
  for (int64_t j = 0; j < nb; ++j) {  // scalar gathers (hardware gathers are slower here)
    for (int k = 0; k < 8; ++k) {
      const scalar_t* row = table + static_cast<int64_t>(s.idx[k][j]) * F;
      scalar_t acc = scalar_t(0);
      for (int f = 0; f < F; ++f) acc += gb[f * kBlock + j] * row[f];
      dot[k * kBlock + j] = acc;
    }
  }
#pragma omp simd
  for (int64_t j = 0; j < nb; ++j) {
    const scalar_t fx = s.frac[0][j], fy = s.frac[1][j], fz = s.frac[2][j];
    const scalar_t x0 = scalar_t(1) - fx, y0 = scalar_t(1) - fy, z0 = scalar_t(1) - fz;
    const scalar_t* d = dot + j;
    const scalar_t dx0 = d[1 * kBlock] - d[0], dx1 = d[3 * kBlock] - d[2 * kBlock];
    const scalar_t dx2 = d[5 * kBlock] - d[4 * kBlock], dx3 = d[7 * kBlock] - d[6 * kBlock];
    const scalar_t dy0 = d[2 * kBlock] - d[0], dy1 = d[3 * kBlock] - d[1 * kBlock];
    const scalar_t dy2 = d[6 * kBlock] - d[4 * kBlock], dy3 = d[7 * kBlock] - d[5 * kBlock];
    const scalar_t dz0 = d[4 * kBlock] - d[0], dz1 = d[5 * kBlock] - d[1 * kBlock];
    const scalar_t dz2 = d[6 * kBlock] - d[2 * kBlock], dz3 = d[7 * kBlock] - d[3 * kBlock];
    gx[j] += res * ((dx0 * y0 + dx1 * fy) * z0 + (dx2 * y0 + dx3 * fy) * fz);
    gy[j] += res * ((dy0 * x0 + dy1 * fx) * z0 + (dy2 * x0 + dy3 * fx) * fz);
    gz[j] += res * ((dz0 * x0 + dz1 * fx) * y0 + (dz2 * x0 + dz3 * fx) * fy);
  }
}

template <typename scalar_t>
void block_table_gradient(const scalar_t* gb, int64_t nb, int F, const BlockScratch<scalar_t>& s,
                          scalar_t* grad_table) {
  for (int64_t j = 0; j < nb; ++j) {
    for (int k = 0; k < 8; ++k) {
      scalar_t* row = grad_table + static_cast<int64_t>(s.idx[k][j]) * F;
      const scalar_t wk = s.w[k][j];
      for (int f = 0; f < F; ++f) row[f] += wk * gb[f * kBlock + j];
    }
  }
}

// Backward: parallel over levels (a level's table rows belong to one thread: no atomics);
// the gradient to the points goes to per-thread x/y/z buffers, summed at the end.
template <typename scalar_t, int FT>
void backward_kernel(const scalar_t* grad_out, int64_t stride, const scalar_t* u,
                     const scalar_t* table, scalar_t* grad_table, scalar_t* grad_u,
                     int64_t n_points, const std::vector<Level>& levels, uint32_t mask, int f_rt) {
  const int F = FT > 0 ? FT : f_rt;
  const int64_t L = static_cast<int64_t>(levels.size()), N = n_points;
  const int nt = static_cast<int>(std::max<int64_t>(1, std::min<int64_t>(at::get_num_threads(), L)));
  std::vector<scalar_t> coords(3 * N);
  split_coordinates(u, 0, N, coords.data(), coords.data() + N, coords.data() + 2 * N);
  std::vector<scalar_t> buffers(grad_u ? static_cast<size_t>(nt) * 3 * N : 0, scalar_t(0));
#pragma omp parallel num_threads(nt)
  {
    auto scratch = std::make_unique<BlockScratch<scalar_t>>();
    BlockScratch<scalar_t>& s = *scratch;
    std::vector<scalar_t> gb(static_cast<size_t>(F) * kBlock), dot(8 * kBlock);
    scalar_t* mine = grad_u ? buffers.data() + static_cast<size_t>(omp_get_thread_num()) * 3 * N
                            : nullptr;
#pragma omp for schedule(dynamic, 1)
    for (int64_t l = 0; l < L; ++l) {
      const scalar_t res = static_cast<scalar_t>(levels[l].res);
      for (int64_t b0 = 0; b0 < N; b0 += kBlock) {
        const int64_t nb = std::min(kBlock, N - b0);
        locate_any(coords.data() + b0, coords.data() + N + b0, coords.data() + 2 * N + b0, nb,
                   levels[l], mask, s);
        const scalar_t* g = grad_out + b0 * stride + l * F;
        for (int64_t j = 0; j < nb; ++j) {
          for (int f = 0; f < F; ++f) gb[f * kBlock + j] = g[j * stride + f];
        }
        if (mine) {
          block_points_gradient<scalar_t, FT>(table, gb.data(), nb, F, res, s, dot.data(),
                                              mine + b0, mine + N + b0, mine + 2 * N + b0);
        }
        if (grad_table) block_table_gradient(gb.data(), nb, F, s, grad_table);
      }
    }
  }
  if (grad_u) {
#pragma omp parallel for schedule(static) num_threads(nt)
    for (int64_t n = 0; n < N; ++n) {
      for (int d = 0; d < 3; ++d) {
        scalar_t acc = scalar_t(0);
        for (int t = 0; t < nt; ++t) acc += buffers[(static_cast<size_t>(t) * 3 + d) * N + n];
        grad_u[3 * n + d] += acc;
      }
    }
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
void oneblob_forward_kernel(const scalar_t* u, int64_t n_points, int64_t dims, scalar_t* out,
                            int64_t stride, int64_t bins) {
  const scalar_t b = static_cast<scalar_t>(bins);
#pragma omp parallel for schedule(static) num_threads(at::get_num_threads())
  for (int64_t n = 0; n < n_points; ++n) {
    for (int64_t d = 0; d < dims; ++d) {
      const scalar_t xb = u[n * dims + d] * b;
      scalar_t* o = out + n * stride + d * bins;
#pragma omp simd
      for (int64_t k = 0; k < bins - 1; ++k) o[k] = quartic_cdf(static_cast<scalar_t>(k + 1) - xb);
      scalar_t left = scalar_t(0);
      for (int64_t k = 0; k < bins - 1; ++k) {
        const scalar_t right = o[k];
        o[k] = right - left;
        left = right;
      }
      o[bins - 1] = scalar_t(1) - left;
    }
  }
}

// Adds the one-blob part of the gradient to gu: d value_k / dx = -B (pdf(k+1 - xB) - pdf(k - xB))
// over interior edges, i.e. edge j (1..B-1) contributes B pdf(j - xB) (g[j] - g[j-1]).
template <typename scalar_t>
void oneblob_backward_kernel(const scalar_t* g, int64_t stride, const scalar_t* u,
                             int64_t n_points, int64_t dims, scalar_t* gu, int64_t bins) {
  const scalar_t b = static_cast<scalar_t>(bins);
#pragma omp parallel for schedule(static) num_threads(at::get_num_threads())
  for (int64_t n = 0; n < n_points; ++n) {
    for (int64_t d = 0; d < dims; ++d) {
      const scalar_t xb = u[n * dims + d] * b;
      const scalar_t* gi = g + n * stride + d * bins;
      scalar_t acc = scalar_t(0);
#pragma omp simd reduction(+ : acc)
      for (int64_t j = 1; j < bins; ++j) {
        acc += quartic_pdf(static_cast<scalar_t>(j) - xb) * (gi[j] - gi[j - 1]);
      }
      gu[n * dims + d] += acc * b;
    }
  }
}

void check_inputs(const at::Tensor& u, const at::Tensor& table) {
  TORCH_CHECK(u.device().is_cpu() && table.device().is_cpu(), "encoding kernels are CPU-only");
  TORCH_CHECK(u.dim() == 2 && u.size(1) == 3, "points must be (N, 3)");
  TORCH_CHECK(table.dim() == 2 && table.size(1) <= kMaxFeatures, "table must be (rows, F<=64)");
  TORCH_CHECK(table.numel() < (int64_t(1) << 31), "table must have fewer than 2^31 entries");
  TORCH_CHECK(u.scalar_type() == table.scalar_type(), "points and table must share a dtype");
  TORCH_CHECK(u.is_contiguous() && table.is_contiguous(), "inputs must be contiguous");
}

void check_blob(const at::Tensor& u, int64_t bins) {
  TORCH_CHECK(u.device().is_cpu() && u.is_contiguous() && u.dim() == 2 && bins > 0,
              "one-blob: contiguous CPU (N, D) input and bins > 0");
}

// Rows of a gradient with unit column stride (a column slice of a wider matrix is fine).
at::Tensor row_major(const at::Tensor& g, at::ScalarType dtype) {
  auto out = g.to(dtype);
  return out.stride(1) == 1 ? out : out.contiguous();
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

// Hash-grid features into columns [0, L*F) of out (row stride out.stride(0)).
void grid_forward_into(const at::Tensor& u, const at::Tensor& table, const std::vector<Level>& lv,
                       int64_t mask, at::Tensor& out) {
  const int F = static_cast<int>(table.size(1));
  AT_DISPATCH_FLOATING_TYPES(table.scalar_type(), "hashgrid_forward", [&] {
    dispatch_features(F, [&](auto ft) {
      forward_kernel<scalar_t, decltype(ft)::value>(
          u.data_ptr<scalar_t>(), table.data_ptr<scalar_t>(), out.data_ptr<scalar_t>(),
          out.stride(0), u.size(0), lv, static_cast<uint32_t>(mask), F);
    });
  });
}

// Gradients from columns [0, L*F) of g; grad_u (if defined) is added to.
void grid_backward_from(const at::Tensor& g, const at::Tensor& u, const at::Tensor& table,
                        const std::vector<Level>& lv, int64_t mask, at::Tensor& grad_table,
                        at::Tensor& grad_u) {
  const int F = static_cast<int>(table.size(1));
  AT_DISPATCH_FLOATING_TYPES(table.scalar_type(), "hashgrid_backward", [&] {
    dispatch_features(F, [&](auto ft) {
      backward_kernel<scalar_t, decltype(ft)::value>(
          g.data_ptr<scalar_t>(), g.stride(0), u.data_ptr<scalar_t>(), table.data_ptr<scalar_t>(),
          grad_table.defined() ? grad_table.data_ptr<scalar_t>() : nullptr,
          grad_u.defined() ? grad_u.data_ptr<scalar_t>() : nullptr, u.size(0), lv,
          static_cast<uint32_t>(mask), F);
    });
  });
}

void blob_forward_into(const at::Tensor& u, int64_t bins, at::Tensor& out) {
  AT_DISPATCH_FLOATING_TYPES(u.scalar_type(), "oneblob_forward", [&] {
    oneblob_forward_kernel<scalar_t>(u.data_ptr<scalar_t>(), u.size(0), u.size(1),
                                     out.data_ptr<scalar_t>(), out.stride(0), bins);
  });
}

void blob_backward_from(const at::Tensor& g, const at::Tensor& u, int64_t bins, at::Tensor& gu) {
  AT_DISPATCH_FLOATING_TYPES(u.scalar_type(), "oneblob_backward", [&] {
    oneblob_backward_kernel<scalar_t>(g.data_ptr<scalar_t>(), g.stride(0), u.data_ptr<scalar_t>(),
                                      u.size(0), u.size(1), gu.data_ptr<scalar_t>(), bins);
  });
}

}  // namespace

at::Tensor oneblob_forward(const at::Tensor& u, int64_t bins) {
  check_blob(u, bins);
  auto out = at::empty({u.size(0), u.size(1) * bins}, u.options());
  blob_forward_into(u, bins, out);
  return out;
}

at::Tensor oneblob_backward(const at::Tensor& grad_out, const at::Tensor& u, int64_t bins) {
  check_blob(u, bins);
  auto g = row_major(grad_out, u.scalar_type());
  TORCH_CHECK(g.size(0) == u.size(0) && g.size(1) == u.size(1) * bins,
              "one-blob: grad_out must be (N, D * bins)");
  auto gu = at::zeros_like(u);
  blob_backward_from(g, u, bins, gu);
  return gu;
}

at::Tensor hashgrid_forward(const at::Tensor& u, const at::Tensor& table, const at::Tensor& levels,
                            int64_t mask) {
  check_inputs(u, table);
  const auto lv = read_levels(levels);
  auto out = at::empty({u.size(0), static_cast<int64_t>(lv.size()) * table.size(1)},
                       table.options());
  grid_forward_into(u, table, lv, mask, out);
  return out;
}

std::vector<at::Tensor> hashgrid_backward(const at::Tensor& grad_out, const at::Tensor& u,
                                          const at::Tensor& table, const at::Tensor& levels,
                                          int64_t mask, bool need_table, bool need_points) {
  check_inputs(u, table);
  const auto lv = read_levels(levels);
  auto g = row_major(grad_out, table.scalar_type());
  TORCH_CHECK(g.size(0) == u.size(0) && g.size(1) == static_cast<int64_t>(lv.size()) * table.size(1),
              "grad_out must be (N, L*F)");
  at::Tensor grad_table = need_table ? at::zeros_like(table) : at::Tensor();
  at::Tensor grad_u = need_points ? at::zeros_like(u) : at::Tensor();
  grid_backward_from(g, u, table, lv, mask, grad_table, grad_u);
  return {grad_table, grad_u};
}

// Both encodings of the field in one (N, L*F + 3*bins) matrix: [hash features | one-blob].
at::Tensor encode_forward(const at::Tensor& u, const at::Tensor& table, const at::Tensor& levels,
                          int64_t mask, int64_t bins) {
  check_inputs(u, table);
  check_blob(u, bins);
  const auto lv = read_levels(levels);
  const int64_t width = static_cast<int64_t>(lv.size()) * table.size(1);
  auto out = at::empty({u.size(0), width + 3 * bins}, table.options());
  grid_forward_into(u, table, lv, mask, out);
  auto blob = out.narrow(1, width, 3 * bins);
  blob_forward_into(u, bins, blob);
  return out;
}

std::vector<at::Tensor> encode_backward(const at::Tensor& grad_out, const at::Tensor& u,
                                        const at::Tensor& table, const at::Tensor& levels,
                                        int64_t mask, int64_t bins, bool need_table,
                                        bool need_points) {
  check_inputs(u, table);
  const auto lv = read_levels(levels);
  const int64_t width = static_cast<int64_t>(lv.size()) * table.size(1);
  auto g = row_major(grad_out, table.scalar_type());
  TORCH_CHECK(g.size(0) == u.size(0) && g.size(1) == width + 3 * bins,
              "grad_out must be (N, L*F + 3*bins)");
  at::Tensor grad_table = need_table ? at::zeros_like(table) : at::Tensor();
  at::Tensor grad_u = need_points ? at::zeros_like(u) : at::Tensor();
  grid_backward_from(g, u, table, lv, mask, grad_table, grad_u);
  if (need_points) blob_backward_from(g.narrow(1, width, 3 * bins), u, bins, grad_u);
  return {grad_table, grad_u};
}

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("forward", &hashgrid_forward, "hash grid forward (points (N,3) in [0,1]) -> (N, L*F)");
  m.def("backward", &hashgrid_backward,
        "hash grid backward -> [grad_table or None, grad_points or None]");
  m.def("oneblob_forward", &oneblob_forward, "one-blob (N, D) in [0,1] -> (N, D*bins)");
  m.def("oneblob_backward", &oneblob_backward, "one-blob gradient to the inputs -> (N, D)");
  m.def("encode_forward", &encode_forward, "[hash grid | one-blob] -> (N, L*F + 3*bins)");
  m.def("encode_backward", &encode_backward, "-> [grad_table or None, grad_points or None]");
}
