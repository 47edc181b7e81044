// White-box oracles for the per-slice engine of core points (paper III-A): insertion order vs
// std::sort, hole counts vs a from-scratch labelling, A(t) and P(t) vs a from-scratch
// marching-squares contour, after every single insertion on random small images.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "../engine/src/slice_topology.h"

using airtree::SliceCorePoint;
using airtree::detail::SliceTopology;

namespace {

struct Image {
  int w = 0, h = 0;
  std::vector<float> v;
};

// Few distinct levels force ties and saddles; `levels` <= 0 gives arbitrary floats.
Image random_image(std::mt19937& rng, int levels) {
  Image im;
  im.w = 6 + int(rng() % 7);
  im.h = 6 + int(rng() % 7);
  im.v.resize(size_t(im.w * im.h));
  std::uniform_real_distribution<float> u(-1200.0f, 400.0f);
  for (float& x : im.v) x = levels > 0 ? float(int(rng() % unsigned(levels)) * 100 - 1000) : u(rng);
  return im;
}

// 8-connected labelling of `in` (row-major); returns the number of components.
int label8(const std::vector<char>& in, int w, int h, std::vector<int>* lab) {
  lab->assign(in.size(), -1);
  int n = 0;
  std::vector<int> stack;
  for (int s = 0; s < w * h; ++s) {
    if (!in[size_t(s)] || (*lab)[size_t(s)] >= 0) continue;
    (*lab)[size_t(s)] = n;
    stack.assign(1, s);
    while (!stack.empty()) {
      const int p = stack.back();
      stack.pop_back();
      const int x = p % w, y = p / w;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= w || yy >= h) continue;
          const int q = yy * w + xx;
          if (in[size_t(q)] && (*lab)[size_t(q)] < 0) {
            (*lab)[size_t(q)] = n;
            stack.push_back(q);
          }
        }
    }
    ++n;
  }
  return n;
}

// Holes of the set C (closed pixels): bounded 4-connected components of its complement; a
// complement pixel on the image border belongs to the unbounded component.
int holes_of(const std::vector<char>& c, int w, int h) {
  std::vector<char> seen(c.size(), 0);
  int holes = 0;
  std::vector<int> stack;
  for (int s = 0; s < w * h; ++s) {
    if (c[size_t(s)] || seen[size_t(s)]) continue;
    bool bounded = true;
    seen[size_t(s)] = 1;
    stack.assign(1, s);
    while (!stack.empty()) {
      const int p = stack.back();
      stack.pop_back();
      const int x = p % w, y = p / w;
      if (x == 0 || y == 0 || x == w - 1 || y == h - 1) bounded = false;
      const int nx[4] = {x + 1, x - 1, x, x}, ny[4] = {y, y, y + 1, y - 1};
      for (int k = 0; k < 4; ++k) {
        if (nx[k] < 0 || ny[k] < 0 || nx[k] >= w || ny[k] >= h) continue;
        const int q = ny[k] * w + nx[k];
        if (!c[size_t(q)] && !seen[size_t(q)]) {
          seen[size_t(q)] = 1;
          stack.push_back(q);
        }
      }
    }
    holes += bounded;
  }
  return holes;
}

// From-scratch marching squares of F (mask over pixels) at isovalue t: the F polygon of every
// grid square, walked around the square (F vertices and interval crossings), area by the
// shoelace formula; contour = polygon edges joining two consecutive crossings. Returns false
// when an interval has equal values at both ends (then t equals both and the crossing is
// undefined: the engine may place it anywhere on the interval).
bool marching_squares(const Image& im, const std::vector<char>& f, double t, double* area,
                      double* perim) {
  *area = 0;
  *perim = 0;
  for (int y = 0; y + 1 < im.h; ++y)
    for (int x = 0; x + 1 < im.w; ++x) {
      const int px[4] = {x, x + 1, x + 1, x}, py[4] = {y, y, y + 1, y + 1};
      bool in[4];
      double val[4];
      int count = 0;
      for (int k = 0; k < 4; ++k) {
        const size_t idx = size_t(py[k] * im.w + px[k]);
        in[k] = f[idx] != 0;
        val[k] = im.v[idx];
        count += in[k];
      }
      if (count == 0) continue;
      double qx[8], qy[8];
      bool cross[8];
      int n = 0;
      for (int k = 0; k < 4; ++k) {
        const int k1 = (k + 1) % 4;
        if (in[k]) {
          qx[n] = px[k];
          qy[n] = py[k];
          cross[n++] = false;
        }
        if (in[k] != in[k1]) {
          const int a = in[k] ? k : k1, b = in[k] ? k1 : k;
          if (!(val[b] > val[a])) return false;
          const double s = (t - val[a]) / (val[b] - val[a]);
          qx[n] = px[a] + s * (px[b] - px[a]);
          qy[n] = py[a] + s * (py[b] - py[a]);
          cross[n++] = true;
        }
      }
      double sa = 0;
      for (int i = 0; i < n; ++i) {
        const int j = (i + 1) % n;
        sa += qx[i] * qy[j] - qx[j] * qy[i];
        if (cross[i] && cross[j]) *perim += std::hypot(qx[j] - qx[i], qy[j] - qy[i]);
      }
      *area += 0.5 * std::fabs(sa);
    }
  return true;
}

}  // namespace

TEST_CASE("insertion order is increasing value with ties broken by row-major index") {
  std::mt19937 rng(11);
  for (int it = 0; it < 60; ++it) {
    Image im = random_image(rng, it % 3 == 0 ? 0 : 4 + it % 5);
    if (it % 4 == 1)  // non-integral values of few levels: the radix path with ties
      for (float& x : im.v) x = x * 0.37f + 0.25f;
    SliceTopology topo;
    topo.reset(im.v.data(), im.w, im.h);
    std::vector<uint32_t> expect(im.v.size());
    for (size_t i = 0; i < expect.size(); ++i) expect[i] = uint32_t(i);
    std::sort(expect.begin(), expect.end(), [&](uint32_t a, uint32_t b) {
      return im.v[a] != im.v[b] ? im.v[a] < im.v[b] : a < b;
    });
    for (size_t r = 0; r < expect.size(); ++r) REQUIRE(topo.pixel_at_rank(r) == expect[r]);
    // Sorting only the pixels <= a limit gives the prefix of that order up to the limit (the
    // radix path with a narrow key span: fewer, wider digits).
    const float limit = im.v[expect[expect.size() / 2]];
    SliceTopology part;
    part.reset(im.v.data(), im.w, im.h, limit);
    size_t below = 0;
    for (float x : im.v) below += !(x > limit);
    REQUIRE(part.sorted_count() == below);
    for (size_t r = 0; r < below; ++r) REQUIRE(part.pixel_at_rank(r) == expect[r]);
  }
}

TEST_CASE(
    "hole counts, sizes and border flags match a from-scratch labelling after every insertion") {
  std::mt19937 rng(12345);
  int checked_with_holes = 0;
  for (int it = 0; it < 150; ++it) {
    const Image im = random_image(rng, it % 4 == 0 ? 0 : 2 + it % 4);
    SliceTopology topo;
    topo.reset(im.v.data(), im.w, im.h);
    std::vector<SliceCorePoint> out;
    std::vector<char> s(im.v.size(), 0), c(im.v.size(), 0);
    std::vector<int> lab;
    for (size_t r = 0; r < topo.pixel_count(); ++r) {
      s[topo.pixel_at_rank(r)] = 1;
      topo.insert_next(-500.0f, &out);
      const int n = label8(s, im.w, im.h, &lab);
      std::vector<int> rep(size_t(n), -1), size(size_t(n), 0);
      std::vector<char> border(size_t(n), 0);
      for (int p = 0; p < im.w * im.h; ++p) {
        if (lab[size_t(p)] < 0) continue;
        const int l = lab[size_t(p)];
        if (rep[size_t(l)] < 0) rep[size_t(l)] = p;
        ++size[size_t(l)];
        const int x = p % im.w, y = p / im.w;
        if (x == 0 || y == 0 || x == im.w - 1 || y == im.h - 1) border[size_t(l)] = 1;
        // Same component in the union-find iff same label.
        REQUIRE(topo.root_of(uint32_t(p)) == topo.root_of(uint32_t(rep[size_t(l)])));
      }
      for (int l = 0; l < n; ++l) {
        for (size_t p = 0; p < c.size(); ++p) c[p] = lab[p] == l;
        const int expect = holes_of(c, im.w, im.h);
        const uint32_t p = uint32_t(rep[size_t(l)]);
        REQUIRE(topo.holes(p) == expect);
        REQUIRE(topo.size(p) == uint32_t(size[size_t(l)]));
        REQUIRE(topo.touches_border(p) == (border[size_t(l)] != 0));
        checked_with_holes += expect > 0;
      }
      // Distinct labels have distinct roots.
      for (int l = 1; l < n; ++l)
        REQUIRE(topo.root_of(uint32_t(rep[size_t(l)])) != topo.root_of(uint32_t(rep[0])));
    }
  }
  CHECK(checked_with_holes > 1000);  // the oracle actually saw holes
}

TEST_CASE(
    "contour area is exact and perimeter within the documented chord error after every insertion") {
  std::mt19937 rng(777);
  // Low enough that the components below it rarely reach the border before merging with
  // brighter (untracked) ones, which exercises the rebuild of sums.
  const float kUpper = -1000.0f;
  double worst_rel = 0, sum_rel = 0;
  long checked = 0, exact_p = 0, skipped = 0;
  uint64_t rebuilt = 0;
  for (int it = 0; it < 200; ++it) {
    Image im = random_image(rng, it % 2 == 0 ? 0 : 3 + it % 5);
    if (it % 3 == 2) {
      // A bright frame: interior components reach the border last, so many untracked ones
      // merge into tracked ones first.
      for (int y = 0; y < im.h; ++y)
        for (int x = 0; x < im.w; ++x)
          if (x == 0 || y == 0 || x == im.w - 1 || y == im.h - 1)
            im.v[size_t(y * im.w + x)] = 400.0f;
    }
    SliceTopology topo;
    topo.reset(im.v.data(), im.w, im.h);
    std::vector<SliceCorePoint> out;
    std::vector<char> s(im.v.size(), 0), f(im.v.size(), 0);
    std::vector<int> lab;
    const size_t n_pix = topo.pixel_count();
    for (size_t r = 0; r < n_pix; ++r) {
      const uint32_t pr = topo.pixel_at_rank(r);
      s[pr] = 1;
      topo.insert_next(kUpper, &out);
      const double tcur = topo.value(pr);
      const double tnext = r + 1 < n_pix ? topo.value(topo.pixel_at_rank(r + 1)) : tcur;
      const int n = label8(s, im.w, im.h, &lab);
      for (int l = 0; l < n; ++l) {
        int rep = -1;
        for (size_t p = 0; p < f.size(); ++p) {
          f[p] = lab[p] == l;
          if (f[p] && rep < 0) rep = int(p);
        }
        float minv = 1e30f;
        for (size_t p = 0; p < f.size(); ++p)
          if (f[p]) minv = std::min(minv, im.v[p]);
        const bool border = topo.touches_border(uint32_t(rep));
        REQUIRE(topo.tracked(uint32_t(rep)) == (!border && minv <= kUpper));
        if (!topo.tracked(uint32_t(rep))) continue;
        for (double t : {tcur, 0.5 * (tcur + tnext), tnext}) {
          double a, per;
          if (!marching_squares(im, f, t, &a, &per)) {
            ++skipped;
            continue;
          }
          REQUIRE(topo.area(uint32_t(rep), t) == doctest::Approx(a).epsilon(1e-9).scale(1e3));
          const double pi = topo.perimeter(uint32_t(rep), t);
          REQUIRE(pi >= per - 1e-6);  // the chord of a convex function lies above it
          if (per < 1e-6) {           // the contour of F at its own value can be a point
            REQUIRE(pi == doctest::Approx(per).scale(1.0).epsilon(1e-6));
            continue;
          }
          const double rel = (pi - per) / per;
          worst_rel = std::max(worst_rel, rel);
          sum_rel += rel;
          exact_p += rel < 1e-9;
          ++checked;
        }
      }
    }
    rebuilt += topo.rebuilt_pixels();
  }
  MESSAGE("perimeter checks: " << checked << ", exact: " << exact_p << ", tie-skipped: " << skipped
                               << ", worst relative error of the chord scheme: " << worst_rel
                               << ", mean: " << sum_rel / double(checked));
  CHECK(checked > 10000);
  // Untracked components (minimum above kUpper) merged into tracked ones, so rebuilt sums were
  // checked too.
  MESSAGE("pixels whose squares were rebuilt: " << rebuilt);
  CHECK(rebuilt > 100);          // 269 with these seeds
  CHECK(exact_p > checked / 2);  // most contours have no 2-adjacent-vertex square in use
  // Measured 0.052 worst (seed 777, random noise, the hardest case: large value swings between
  // neighbouring squares); documented in slice_topology.h.
  CHECK(worst_rel < 0.08);
}

TEST_CASE("square contributions reproduce the unit square and a single vertex triangle") {
  // Hand-computed: F = {q0} with va = 0, vb = vd = 10, at t = 5: legs 0.5, area 0.125,
  // segment length sqrt(0.5).
  const float v[4] = {0, 10, 20, 10};
  const auto c = airtree::detail::square_contribution(v, 1u);
  CHECK(c.a0 + c.a1 * 5 + c.a2 * 25 == doctest::Approx(0.125));
  CHECK(c.p0 + c.p1 * 5 == doctest::Approx(std::sqrt(0.5)));
  const auto full = airtree::detail::square_contribution(v, 15u);
  CHECK(full.a0 == 1.0);
  CHECK(full.p0 == 0.0);
}

TEST_CASE(
    "stopping above the brightest pixel changes nothing; an early stop ends admissible "
    "components") {
  std::mt19937 rng(777);
  for (int it = 0; it < 60; ++it) {
    const Image im = random_image(rng, 2 + it % 4);
    float hi = -1e30f;
    for (float x : im.v) hi = std::max(hi, x);
    SliceTopology full, stopped;
    std::vector<SliceCorePoint> a, b;
    full.reset(im.v.data(), im.w, im.h);
    full.run(1e9f, &a);
    stopped.reset(im.v.data(), im.w, im.h);
    stopped.run(1e9f, &b, hi + 1.0f);
    REQUIRE(a.size() == b.size());
    for (size_t i = 0; i < a.size(); ++i) {
      CHECK(a[i].u == b[i].u);
      CHECK(a[i].v == b[i].v);
      CHECK(a[i].uncertainty == b[i].uncertainty);
    }
    // An early stop inside the image: sorting only what the sweep reaches (as core points do)
    // emits the same points, in the same order, as sorting everything and stopping.
    std::vector<float> sorted_v = im.v;
    std::sort(sorted_v.begin(), sorted_v.end());
    const float stop = sorted_v[sorted_v.size() * size_t(1 + it % 3) / 4];
    SliceTopology all_sorted, part_sorted;
    std::vector<SliceCorePoint> c, d;
    all_sorted.reset(im.v.data(), im.w, im.h);
    all_sorted.run(1e9f, &c, stop);
    part_sorted.reset(im.v.data(), im.w, im.h, stop);
    part_sorted.run(1e9f, &d, stop);
    REQUIRE(c.size() == d.size());
    for (size_t i = 0; i < c.size(); ++i) {
      CHECK(c[i].u == d[i].u);
      CHECK(c[i].v == d[i].v);
      CHECK(c[i].uncertainty == d[i].uncertainty);
      CHECK(c[i].threshold == d[i].threshold);
      CHECK(c[i].size == d[i].size);
    }
  }
  // A dark pit (5 pixels) in a ramp that rises towards the border: stopped before the ramp's top,
  // the pit is still admissible and is emitted at its centroid by the stop itself.
  const int w = 15, h = 15;
  std::vector<float> img(size_t(w * h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      img[size_t(y * w + x)] = float(10 * (std::abs(x - 7) + std::abs(y - 7)));
  img[size_t(7 * w + 7)] = -100.0f;
  img[size_t(7 * w + 6)] = img[size_t(7 * w + 8)] = img[size_t(6 * w + 7)] =
      img[size_t(8 * w + 7)] = -50.0f;
  SliceTopology topo;
  std::vector<SliceCorePoint> out;
  topo.reset(img.data(), w, h);
  topo.run(1e9f, &out, 45.0f);
  REQUIRE(out.size() == 1);
  CHECK(out[0].u == doctest::Approx(7.0));
  CHECK(out[0].v == doctest::Approx(7.0));
  CHECK(out[0].threshold < 45.0f);
}

TEST_CASE(
    "a size cap in run() keeps exactly the capped points of the uncapped run, in the same order") {
  // Oracle: the run without a cap, filtered by size afterwards (what core points did before the
  // cap reached the sweep). Small random images and larger smooth ones with a bright frame (so
  // that big interior components stay tracked long enough for the cap to matter).
  std::mt19937 rng(4242);
  std::vector<Image> images;
  for (int it = 0; it < 40; ++it) images.push_back(random_image(rng, it % 3 == 0 ? 0 : 3 + it % 5));
  for (int it = 0; it < 12; ++it) {
    Image im;
    im.w = 30 + int(rng() % 20);
    im.h = 30 + int(rng() % 20);
    std::vector<float> white(size_t(im.w * im.h));
    std::normal_distribution<float> g(0.0f, 1.0f);
    for (float& x : white) x = g(rng);
    im.v.assign(white.size(), 0.0f);
    for (int y = 0; y < im.h; ++y)
      for (int x = 0; x < im.w; ++x) {
        float acc = 0;
        for (int dy = -2; dy <= 2; ++dy)
          for (int dx = -2; dx <= 2; ++dx) {
            const int xx = std::min(im.w - 1, std::max(0, x + dx));
            const int yy = std::min(im.h - 1, std::max(0, y + dy));
            acc += white[size_t(yy * im.w + xx)];
          }
        const bool frame = x < 2 || y < 2 || x >= im.w - 2 || y >= im.h - 2;
        im.v[size_t(y * im.w + x)] = frame ? 500.0f : -850.0f + 40.0f * acc;
      }
    images.push_back(im);
  }
  long kept = 0, skipped_large = 0;
  for (const Image& im : images)
    for (float upper : {-820.0f, 1e9f})
      for (float stop : {std::numeric_limits<float>::infinity(), -800.0f})
        for (uint32_t cap : {1u, 2u, 3u, 5u, 8u, 20u, 60u, 200u}) {
          SliceTopology full, capped;
          std::vector<SliceCorePoint> a, b;
          full.reset(im.v.data(), im.w, im.h, stop);
          full.run(upper, &a, stop);
          capped.reset(im.v.data(), im.w, im.h, stop);
          capped.run(upper, &b, stop, cap);
          std::vector<SliceCorePoint> fa, fb;
          for (const SliceCorePoint& q : a)
            if (q.size <= cap) fa.push_back(q);
          for (const SliceCorePoint& q : b)
            if (q.size <= cap) fb.push_back(q);
          skipped_large += long(a.size() - fa.size()) - long(b.size() - fb.size());
          REQUIRE(fa.size() == fb.size());
          for (size_t i = 0; i < fa.size(); ++i) {
            REQUIRE(fa[i].u == fb[i].u);
            REQUIRE(fa[i].v == fb[i].v);
            REQUIRE(fa[i].uncertainty == fb[i].uncertainty);
            REQUIRE(fa[i].threshold == fb[i].threshold);
            REQUIRE(fa[i].size == fb[i].size);
          }
          kept += long(fa.size());
        }
  MESSAGE("capped points compared: " << kept
                                     << ", oversized points no longer produced: " << skipped_large);
  CHECK(kept > 1000);
  CHECK(skipped_large > 100);  // the cap did stop tracking components that would have emitted
}
