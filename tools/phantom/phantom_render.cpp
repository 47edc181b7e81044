// The phantom rendered into voxels: tissues, vessels, walls and lumina, then partial-volume blur,
// slice gain drift and noise (see phantom.h).
#include "phantom_internal.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>

namespace airtree {
namespace phantom_detail {
namespace {

// For a row at fixed (y, z) the (y, z) interpolation is done once per lattice column.
struct ValueNoise {
  uint64_t seed;
  double pitch;
  double lattice(int64_t ix, int64_t iy, int64_t iz) const {
    const uint64_t h = mix64(seed ^ (uint64_t(ix + 4096) * 0x9E3779B97F4A7C15ull) ^
                             (uint64_t(iy + 4096) * 0xC2B2AE3D27D4EB4Full) ^
                             (uint64_t(iz + 4096) * 0x165667B19E3779F9ull));
    return double(h >> 11) * (2.0 / 9007199254740992.0) - 1.0;
  }
  static double smooth(double f) { return f * f * (3 - 2 * f); }
  // Fills col[c] for lattice x indices ix0 .. ix0 + count - 1 at (y, z).
  void row(double y, double z, int64_t ix0, int64_t count, std::vector<double>* col) const {
    const double fy = y / pitch, fz = z / pitch;
    const int64_t iy = int64_t(std::floor(fy)), iz = int64_t(std::floor(fz));
    const double ty = smooth(fy - double(iy)), tz = smooth(fz - double(iz));
    col->resize(size_t(count));
    for (int64_t c = 0; c < count; ++c) {
      const int64_t ix = ix0 + c;
      const double v00 = lattice(ix, iy, iz), v10 = lattice(ix, iy + 1, iz);
      const double v01 = lattice(ix, iy, iz + 1), v11 = lattice(ix, iy + 1, iz + 1);
      (*col)[size_t(c)] = (v00 * (1 - ty) + v10 * ty) * (1 - tz) + (v01 * (1 - ty) + v11 * ty) * tz;
    }
  }
};

// Row span [i_lo, i_hi] of voxel centres whose x lies within [x_lo, x_hi]; false when empty.
bool x_span(const VolumeGeometry& g, double x_lo, double x_hi, int64_t* i_lo, int64_t* i_hi) {
  const double a = (x_lo - g.origin[0]) / g.spacing[0], b = (x_hi - g.origin[0]) / g.spacing[0];
  *i_lo = std::max<int64_t>(0, int64_t(std::ceil(a)));
  *i_hi = std::min<int64_t>(g.dims[0] - 1, int64_t(std::floor(b)));
  return *i_lo <= *i_hi;
}

std::vector<float> gaussian_kernel(double sigma) {
  const int radius = std::max(1, int(std::ceil(3.0 * sigma)));
  std::vector<float> k(size_t(2 * radius + 1));
  double sum = 0;
  for (int t = -radius; t <= radius; ++t)
    sum += (k[size_t(t + radius)] = float(std::exp(-0.5 * t * t / (sigma * sigma))));
  for (float& v : k) v = float(v / sum);
  return k;
}

// Blurs n values spaced by `stride` floats in src into dst (same layout), edges replicated.
// The inner loop runs over `width` contiguous lanes so that rows or slices blur together.
void blur_lanes(const float* src, float* dst, int64_t n, int64_t stride, int64_t width,
                const std::vector<float>& kern) {
  const int64_t radius = int64_t(kern.size() / 2);
  for (int64_t p = 0; p < n; ++p) {
    float* out = dst + p * stride;
    for (int64_t x = 0; x < width; ++x) out[x] = 0;
    for (int64_t t = -radius; t <= radius; ++t) {
      const int64_t q = std::min(n - 1, std::max<int64_t>(0, p + t));
      const float w = kern[size_t(t + radius)];
      const float* in = src + q * stride;
      for (int64_t x = 0; x < width; ++x) out[x] += w * in[x];
    }
  }
}

// Separable Gaussian blur of the int16 volume in place: x and y per slice through a float slice,
// then z per row j through a float block of (dims[2] x dims[0]) values.
void blur_volume(const VolumeGeometry& g, const double sigma_vox, int16_t* vol) {
  const int64_t nx = g.dims[0], ny = g.dims[1], nz = g.dims[2];
  const std::vector<float> kern = gaussian_kernel(sigma_vox);
  const int64_t radius = int64_t(kern.size() / 2);
  std::vector<float> a(size_t(nx * ny)), b(size_t(nx * ny));
  std::vector<float> line(size_t(nx + 2 * radius));
  for (int64_t k = 0; k < nz; ++k) {
    int16_t* s = vol + k * nx * ny;
    for (int64_t v = 0; v < nx * ny; ++v) a[size_t(v)] = s[v];
    // x: per row through a padded line (replicated edges).
    for (int64_t j = 0; j < ny; ++j) {
      const float* in = a.data() + j * nx;
      for (int64_t i = 0; i < nx + 2 * radius; ++i)
        line[size_t(i)] = in[std::min(nx - 1, std::max<int64_t>(0, i - radius))];
      float* out = b.data() + j * nx;
      for (int64_t i = 0; i < nx; ++i) {
        float acc = 0;
        for (int64_t t = 0; t <= 2 * radius; ++t) acc += kern[size_t(t)] * line[size_t(i + t)];
        out[i] = acc;
      }
    }
    blur_lanes(b.data(), a.data(), ny, nx, nx, kern);  // y
    for (int64_t v = 0; v < nx * ny; ++v) s[v] = int16_t(std::nearbyint(a[size_t(v)]));
  }
  std::vector<float> c(size_t(nx * nz)), d(size_t(nx * nz));
  for (int64_t j = 0; j < ny; ++j) {
    for (int64_t k = 0; k < nz; ++k) {
      const int16_t* row = vol + (k * ny + j) * nx;
      for (int64_t i = 0; i < nx; ++i) c[size_t(k * nx + i)] = row[i];
    }
    blur_lanes(c.data(), d.data(), nz, nx, nx, kern);  // z
    for (int64_t k = 0; k < nz; ++k) {
      int16_t* row = vol + (k * ny + j) * nx;
      for (int64_t i = 0; i < nx; ++i) row[i] = int16_t(std::nearbyint(d[size_t(k * nx + i)]));
    }
  }
}

void paint(const PhantomParams& params, const VolumeGeometry& g, const Anatomy& an,
           const PhantomTruth& truth, int16_t* vol) {
  const int64_t nx = g.dims[0], ny = g.dims[1], nz = g.dims[2];
  const uint64_t nxy = uint64_t(nx) * uint64_t(ny);
  std::fill(vol, vol + nxy * uint64_t(nz), int16_t(kHuAir));
  const ValueNoise tex[2] = {{mix64(params.seed * 31 + 2), 11.0},
                             {mix64(params.seed * 31 + 3), 3.8}};
  const double amp[2] = {0.65 * params.lung_texture_hu, 0.35 * params.lung_texture_hu};
  std::vector<double> col[2];
  for (int64_t k = 0; k < nz; ++k) {
    const double z = g.origin[2] + g.spacing[2] * double(k);
    for (int64_t j = 0; j < ny; ++j) {
      const double y = g.origin[1] + g.spacing[1] * double(j);
      int16_t* row = vol + uint64_t(k) * nxy + uint64_t(j) * uint64_t(nx);
      int64_t lo, hi;
      const double by = (y - kBodyCy) / kBodyAy;
      if (by * by >= 1) continue;
      const double bx = kBodyAx * std::sqrt(1 - by * by);
      if (x_span(g, -bx, bx, &lo, &hi)) std::fill(row + lo, row + hi + 1, int16_t(kHuTissue));
      const double fy = (y - kFatCy) / kFatAy;
      if (z >= kFatBottomZ && fy * fy < 1) {
        const double fx = kFatAx * std::sqrt(1 - fy * fy);
        if (x_span(g, -fx, fx, &lo, &hi)) std::fill(row + lo, row + hi + 1, int16_t(kHuFat));
      }
      const double ly = (y - kLungCy) / kLungAy, lz = (z - kLungCz) / kLungAz;
      const double l2 = 1 - ly * ly - lz * lz;
      if (l2 <= 0) continue;
      const double lx = kLungAx * std::sqrt(l2);
      for (int side = -1; side <= 1; side += 2) {
        if (!x_span(g, side * kLungCx - lx, side * kLungCx + lx, &lo, &hi)) continue;
        // Texture: per octave, interpolate the lattice in (y, z) once per lattice column.
        int64_t ix0[2];
        for (int o = 0; o < 2; ++o) {
          const double x_lo = g.origin[0] + g.spacing[0] * double(lo),
                       x_hi = g.origin[0] + g.spacing[0] * double(hi);
          ix0[o] = int64_t(std::floor(x_lo / tex[o].pitch));
          tex[o].row(y, z, ix0[o], int64_t(std::floor(x_hi / tex[o].pitch)) - ix0[o] + 2, &col[o]);
        }
        for (int64_t i = lo; i <= hi; ++i) {
          const double x = g.origin[0] + g.spacing[0] * double(i);
          double v = kHuLung;
          for (int o = 0; o < 2; ++o) {
            const double fx = x / tex[o].pitch;
            const int64_t ix = int64_t(std::floor(fx));
            const double t = ValueNoise::smooth(fx - double(ix));
            const size_t c = size_t(ix - ix0[o]);
            v += amp[o] * (col[o][c] * (1 - t) + col[o][c + 1] * t);
          }
          row[i] = to_i16(v);
        }
      }
    }
  }
  const double zmax = 0.5 * double(nz) * g.spacing[2] + 20;
  for (const PhantomVessel& s : an.vessels)
    for_each_in_capsule(g, s.a_mm, s.b_mm, s.radius_mm,
                        [&](uint64_t v) { vol[v] = int16_t(kHuVessel); });
  if (params.esophagus)
    for_each_in_capsule(g, V3{kEsoX, kEsoY, -zmax}, V3{kEsoX, kEsoY, zmax}, kEsoR,
                        [&](uint64_t v) { vol[v] = int16_t(kHuEso); });
  // Walls of every branch first, then every lumen, so that no wall covers a neighbour's lumen at a
  // junction: the painted lumen is exactly phantom_lumen_mask().
  for (const Node& n : an.nodes) {
    const int16_t w = to_i16(n.wall_hu);
    for_each_in_polyline(g, n.branch.centreline_mm, n.branch.radius_mm + n.branch.wall_mm,
                         [&](uint64_t v) { vol[v] = w; });
  }
  for (const Node& n : an.nodes)
    for_each_in_polyline(g, n.branch.centreline_mm, n.branch.radius_mm,
                         [&](uint64_t v) { vol[v] = int16_t(kHuAir); });
  if (truth.has_esophagus_air)
    for_each_in_capsule(g, truth.esophagus_air_mm[0], truth.esophagus_air_mm[1],
                        truth.esophagus_air_radius_mm,
                        [&](uint64_t v) { vol[v] = int16_t(kHuAir); });
}

}  // namespace
}  // namespace phantom_detail

using namespace phantom_detail;

Status make_phantom(const PhantomParams& params, std::vector<int16_t>* hu, VolumeGeometry* geometry,
                    PhantomTruth* truth) {
  VolumeGeometry g;
  AIRTREE_TRY(phantom_geometry(params, &g));
  try {
    const Anatomy an = build_anatomy(params, 0.5 * double(g.dims[2]) * g.spacing[2]);
    fill_truth(params, g, an, truth);
    hu->assign(size_t(g.voxel_count()), 0);
    int16_t* vol = hu->data();
    paint(params, g, an, *truth, vol);
    if (params.blur_sigma_vox > 0) blur_volume(g, params.blur_sigma_vox, vol);
    // Gain drift on HU + 1024, then scanner noise (counter-based: voxel v always gets the same
    // draw for a given seed). Sum of four 16-bit uniforms: mean 2, variance 1/3.
    const uint64_t nxy = uint64_t(g.dims[0]) * uint64_t(g.dims[1]);
    const uint64_t noise_seed = mix64(params.seed * 31 + 5);
    const double noise_scale = params.noise_hu * std::sqrt(3.0) / 65536.0;
    for (int64_t k = 0; k < g.dims[2]; ++k) {
      const double gain = truth->slice_gain[size_t(k)];
      int16_t* s = vol + uint64_t(k) * nxy;
      const uint64_t base = uint64_t(k) * nxy;
      for (uint64_t v = 0; v < nxy; ++v) {
        double x = (double(s[v]) + 1024.0) * gain - 1024.0;
        if (params.noise_hu > 0) {
          const uint64_t h = mix64(noise_seed ^ ((base + v) * 0x9E3779B97F4A7C15ull));
          const double sum = double(h & 0xFFFF) + double((h >> 16) & 0xFFFF) +
                             double((h >> 32) & 0xFFFF) + double(h >> 48) - 2.0 * 65535.0;
          x += noise_scale * sum;
        }
        s[v] = to_i16(x);
      }
    }
  } catch (const std::bad_alloc&) {
    hu->clear();
    hu->shrink_to_fit();
    return Status::Error(
        StatusCode::kLimitExceeded,
        "phantom: cannot allocate " + std::to_string(g.voxel_count() * 2) + " bytes");
  }
  *geometry = g;
  return Status::Ok();
}

Status phantom_lumen_mask(const PhantomTruth& truth, const VolumeGeometry& geometry,
                          std::vector<uint8_t>* mask) {
  for (int d = 0; d < 3; ++d)
    AIRTREE_FAIL_IF(geometry.dims[d] <= 0, StatusCode::kInvalidArgument, "phantom: empty geometry");
  double probe[3];
  const double zero[3] = {0, 0, 0};
  AIRTREE_FAIL_IF(!geometry.world_to_index(zero, probe), StatusCode::kInvalidArgument,
                  "phantom: singular direction matrix");
  try {
    mask->assign(size_t(geometry.voxel_count()), 0);
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, "phantom: cannot allocate the lumen mask");
  }
  uint8_t* m = mask->data();
  for (const PhantomBranch& b : truth.branches)
    for_each_in_polyline(geometry, b.centreline_mm, b.radius_mm, [&](uint64_t v) { m[v] = 1; });
  return Status::Ok();
}

}  // namespace airtree