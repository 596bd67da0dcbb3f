// The multiresolution hash grid on CPU, forward and backward fused per point: corner rows and
// trilinear weights are computed in registers, never stored. The same cells, hashing and row
// layout as HashGridEncoding's torch path (tiny-cuda-nn's grid).
//
// Forward threads over points. Backward threads over levels: each level owns its own rows of
// the table, so threads never write the same row and need neither atomics nor partial tables.
#include <torch/extension.h>

#include <ATen/Parallel.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace {

constexpr uint32_t kPrimes[3] = {1u, 2654435761u, 805459861u};

struct Grid {
  const float* scales;    // [L]
  const int32_t* offsets; // [L] first row of each level
  const int32_t* sizes;   // [L] rows of each level
  const int32_t* strides; // [L] vertices a side
  int64_t levels;
  int64_t dense_levels;
  uint32_t hash_mask;
};

// Rows [8] and weights [8] of point p at level l, corner order i + 2j + 4k (x fastest); the
// point's fractions in its cell [3] too where `frac_out` is given (the points' gradient reads them).
inline void corners(const Grid& g, const float* x, int64_t l, int64_t rows[8], float w[8], float* frac_out = nullptr) {
  const float scale = g.scales[l];
  int32_t cell[3];
  float frac[3];
  for (int a = 0; a < 3; ++a) {
    const float v = std::fmin(std::fmax(x[a], 0.0f), 1.0f) * scale + 0.5f;
    const float c = std::floor(v);
    cell[a] = static_cast<int32_t>(c);
    frac[a] = v - c;
  }
  const int64_t offset = g.offsets[l];
  if (l < g.dense_levels) {
    const int32_t s = g.strides[l];
    const int32_t size = g.sizes[l];
    for (int c = 0; c < 8; ++c) {
      const int i = c & 1, j = (c >> 1) & 1, k = (c >> 2) & 1;
      int32_t r = (cell[0] + i) + (cell[1] + j) * s + (cell[2] + k) * s * s;
      // the last cell's far corner wraps around the level's rows, as in tiny-cuda-nn; cells are
      // >= 0 and r < 2 * size (size >= s^3), so one subtraction is the remainder
      if (r >= size) r -= size;
      rows[c] = offset + r;
    }
  } else {
    for (int c = 0; c < 8; ++c) {
      const int i = c & 1, j = (c >> 1) & 1, k = (c >> 2) & 1;
      const uint32_t h = (static_cast<uint32_t>(cell[0] + i) * kPrimes[0]) ^
                         (static_cast<uint32_t>(cell[1] + j) * kPrimes[1]) ^
                         (static_cast<uint32_t>(cell[2] + k) * kPrimes[2]);
      rows[c] = offset + static_cast<int64_t>(h & g.hash_mask);
    }
  }
  for (int c = 0; c < 8; ++c) {
    const int i = c & 1, j = (c >> 1) & 1, k = (c >> 2) & 1;
    const float wx = i ? frac[0] : 1.0f - frac[0];
    const float wy = j ? frac[1] : 1.0f - frac[1];
    const float wz = k ? frac[2] : 1.0f - frac[2];
    w[c] = (wx * wy) * wz;
  }
  if (frac_out != nullptr)
    for (int a = 0; a < 3; ++a) frac_out[a] = frac[a];
}

Grid make_grid(const torch::Tensor& scales, const torch::Tensor& offsets, const torch::Tensor& sizes,
               const torch::Tensor& strides, int64_t dense_levels, int64_t hash_mask) {
  return Grid{scales.data_ptr<float>(),  offsets.data_ptr<int32_t>(), sizes.data_ptr<int32_t>(),
              strides.data_ptr<int32_t>(), scales.size(0), dense_levels, static_cast<uint32_t>(hash_mask)};
}

void check(const torch::Tensor& points, const torch::Tensor& table) {
  TORCH_CHECK(points.device().is_cpu() && table.device().is_cpu(), "hash grid cpp backend: CPU tensors only");
  TORCH_CHECK(points.dim() == 2 && points.size(1) == 3, "points must be [P, 3]");
  TORCH_CHECK(points.scalar_type() == torch::kFloat32 && table.scalar_type() == torch::kFloat32,
              "hash grid cpp backend: float32 points and table");
  TORCH_CHECK(points.is_contiguous() && table.is_contiguous(), "points and table must be contiguous");
}

}  // namespace

// The corners of the point `ahead` points on are computed and their rows prefetched while the
// current point is interpolated: on tables larger than the cache, the random row reads are the cost.
constexpr int64_t kAhead = 4;

// Features of points [begin, end) at every level; F known at compile time where templated (0: f).
// Level-outer, so that one level's rows stay in cache across the chunk.
template <int F>
void forward_chunk(const Grid& g, const float* x, const float* t, float* o, int64_t f, int64_t begin, int64_t end) {
  const int64_t nf = F > 0 ? F : f;
  int64_t rows[kAhead][8];
  float w[kAhead][8];
  for (int64_t l = 0; l < g.levels; ++l) {
    for (int64_t p = begin; p < std::min(begin + kAhead, end); ++p) corners(g, x + 3 * p, l, rows[p % kAhead], w[p % kAhead]);
    for (int64_t p = begin; p < end; ++p) {
      const int64_t slot = p % kAhead;
      float acc[F > 0 ? F : 1];
      float* dst = o + (p * g.levels + l) * nf;
      float* out = F > 0 ? acc : dst;
      for (int64_t q = 0; q < nf; ++q) out[q] = 0.0f;
      for (int c = 0; c < 8; ++c) {
        const float* src = t + rows[slot][c] * nf;
        for (int64_t q = 0; q < nf; ++q) out[q] += w[slot][c] * src[q];
      }
      if (F > 0)
        for (int64_t q = 0; q < nf; ++q) dst[q] = acc[q];
      if (p + kAhead < end) {  // this slot now holds the point kAhead on
        corners(g, x + 3 * (p + kAhead), l, rows[slot], w[slot]);
        for (int c = 0; c < 8; ++c) __builtin_prefetch(t + rows[slot][c] * nf, 0, 1);
      }
    }
  }
}

// Table gradient rows of levels [begin, end) from every point.
template <int F>
void backward_levels(const Grid& g, const float* x, const float* go, float* gt, int64_t n, int64_t f, int64_t begin,
                     int64_t end) {
  const int64_t nf = F > 0 ? F : f;
  int64_t rows[kAhead][8];
  float w[kAhead][8];
  for (int64_t l = begin; l < end; ++l) {
    // each thread zeroes its own levels' rows: the page faults of a fresh table spread over threads
    std::fill(gt + int64_t(g.offsets[l]) * nf, gt + (int64_t(g.offsets[l]) + g.sizes[l]) * nf, 0.0f);
    for (int64_t p = 0; p < std::min(kAhead, n); ++p) corners(g, x + 3 * p, l, rows[p % kAhead], w[p % kAhead]);
    for (int64_t p = 0; p < n; ++p) {
      const int64_t slot = p % kAhead;
      const float* src = go + (p * g.levels + l) * nf;
      for (int c = 0; c < 8; ++c) {
        float* dst = gt + rows[slot][c] * nf;
        for (int64_t q = 0; q < nf; ++q) dst[q] += w[slot][c] * src[q];
      }
      if (p + kAhead < n) {
        corners(g, x + 3 * (p + kAhead), l, rows[slot], w[slot]);
        for (int c = 0; c < 8; ++c) __builtin_prefetch(gt + rows[slot][c] * nf, 1, 1);
      }
    }
  }
}

// Gradients at points [begin, end) of a loss whose gradient at the features is go [P, L * F]:
// through each corner's trilinear weight, whose derivative along an axis swaps that axis' term
// (1 - f, f) for (-1, 1), times the level's scale; none outside the unit cube (the clamp).
template <int F>
void point_grad_chunk(const Grid& g, const float* x, const float* t, const float* go, float* gx, int64_t f,
                      int64_t begin, int64_t end) {
  const int64_t nf = F > 0 ? F : f;
  int64_t rows[8];
  float w[8];
  for (int64_t p = begin; p < end; ++p) {
    const float* xp = x + 3 * p;
    float acc[3] = {0.0f, 0.0f, 0.0f};
    for (int64_t l = 0; l < g.levels; ++l) {
      float frac[3];
      corners(g, xp, l, rows, w, frac);
      const float scale = g.scales[l];
      const float* gp = go + (p * g.levels + l) * nf;
      for (int c = 0; c < 8; ++c) {
        const float* src = t + rows[c] * nf;
        float dot = 0.0f;
        for (int64_t q = 0; q < nf; ++q) dot += gp[q] * src[q];
        const int i = c & 1, j = (c >> 1) & 1, k = (c >> 2) & 1;
        const float wx = i ? frac[0] : 1.0f - frac[0];
        const float wy = j ? frac[1] : 1.0f - frac[1];
        const float wz = k ? frac[2] : 1.0f - frac[2];
        const float d = dot * scale;
        acc[0] += (i ? d : -d) * wy * wz;
        acc[1] += (j ? d : -d) * wx * wz;
        acc[2] += (k ? d : -d) * wx * wy;
      }
    }
    for (int a = 0; a < 3; ++a) gx[3 * p + a] = (xp[a] >= 0.0f && xp[a] <= 1.0f) ? acc[a] : 0.0f;
  }
}

// points [P, 3], table [E, F] -> [P, L * F] (level-major features of each point)
torch::Tensor forward(torch::Tensor points, torch::Tensor table, torch::Tensor scales, torch::Tensor offsets,
                      torch::Tensor sizes, torch::Tensor strides, int64_t dense_levels, int64_t hash_mask) {
  check(points, table);
  const Grid g = make_grid(scales, offsets, sizes, strides, dense_levels, hash_mask);
  const int64_t n = points.size(0), f = table.size(1);
  auto out = torch::empty({n, g.levels * f}, table.options());
  const float* x = points.data_ptr<float>();
  const float* t = table.data_ptr<float>();
  float* o = out.data_ptr<float>();
  at::parallel_for(0, n, 2048, [&](int64_t begin, int64_t end) {
    switch (f) {
      case 2: forward_chunk<2>(g, x, t, o, f, begin, end); break;
      case 4: forward_chunk<4>(g, x, t, o, f, begin, end); break;
      case 8: forward_chunk<8>(g, x, t, o, f, begin, end); break;
      default: forward_chunk<0>(g, x, t, o, f, begin, end);
    }
  });
  return out;
}

// grad_out [P, L * F] -> gradient of the table [rows, F]
torch::Tensor backward(torch::Tensor grad_out, torch::Tensor points, int64_t rows_total, torch::Tensor scales,
                       torch::Tensor offsets, torch::Tensor sizes, torch::Tensor strides, int64_t dense_levels,
                       int64_t hash_mask) {
  grad_out = grad_out.contiguous().to(torch::kFloat32);
  const Grid g = make_grid(scales, offsets, sizes, strides, dense_levels, hash_mask);
  const int64_t n = points.size(0), f = grad_out.size(1) / g.levels;
  TORCH_CHECK(rows_total == int64_t(g.offsets[g.levels - 1]) + g.sizes[g.levels - 1],
              "the table's rows must be the levels' rows");
  auto grad = torch::empty({rows_total, f}, grad_out.options());  // every row zeroed by its level's thread
  const float* x = points.data_ptr<float>();
  const float* go = grad_out.data_ptr<float>();
  float* gt = grad.data_ptr<float>();
  at::parallel_for(0, g.levels, 1, [&](int64_t begin, int64_t end) {
    switch (f) {
      case 2: backward_levels<2>(g, x, go, gt, n, f, begin, end); break;
      case 4: backward_levels<4>(g, x, go, gt, n, f, begin, end); break;
      case 8: backward_levels<8>(g, x, go, gt, n, f, begin, end); break;
      default: backward_levels<0>(g, x, go, gt, n, f, begin, end);
    }
  });
  return grad;
}

// grad_out [P, L * F] -> gradient at the points [P, 3] (where cameras are refined)
torch::Tensor point_backward(torch::Tensor grad_out, torch::Tensor points, torch::Tensor table, torch::Tensor scales,
                             torch::Tensor offsets, torch::Tensor sizes, torch::Tensor strides, int64_t dense_levels,
                             int64_t hash_mask) {
  check(points, table);
  grad_out = grad_out.contiguous().to(torch::kFloat32);
  const Grid g = make_grid(scales, offsets, sizes, strides, dense_levels, hash_mask);
  const int64_t n = points.size(0), f = table.size(1);
  auto grad = torch::empty({n, 3}, points.options());
  const float* x = points.data_ptr<float>();
  const float* t = table.data_ptr<float>();
  const float* go = grad_out.data_ptr<float>();
  float* gx = grad.data_ptr<float>();
  at::parallel_for(0, n, 2048, [&](int64_t begin, int64_t end) {
    switch (f) {
      case 2: point_grad_chunk<2>(g, x, t, go, gx, f, begin, end); break;
      case 4: point_grad_chunk<4>(g, x, t, go, gx, f, begin, end); break;
      case 8: point_grad_chunk<8>(g, x, t, go, gx, f, begin, end); break;
      default: point_grad_chunk<0>(g, x, t, go, gx, f, begin, end);
    }
  });
  return grad;
}

// Distinct threads that at::parallel_for runs `n` one-item chunks on: 1 where the library was
// built without OpenMP, whatever torch's thread count (the build's flags are what this checks).
int64_t loop_threads(int64_t n) {
  std::vector<char> used(at::get_num_threads(), 0);
  at::parallel_for(0, n, 1, [&](int64_t, int64_t) { used[at::get_thread_num()] = 1; });
  return std::count(used.begin(), used.end(), 1);
}

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("forward", &forward, "hash grid forward (CPU)");
  m.def("backward", &backward, "hash grid backward to the table (CPU)");
  m.def("point_backward", &point_backward, "hash grid backward to the points (CPU)");
  m.def("loop_threads", &loop_threads, "threads of a parallel loop of n items");
}
