// Per-slice engine of core points (paper III-A): sorted insertion into a union-find with hole
// counting (the a/b rule), incremental marching-squares area and perimeter, the expansion
// measure (1) and emission of core points. See slice_topology.h for the model.
#include "slice_topology.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

namespace airtree {
namespace detail {
namespace {

// Ring of the 8 neighbours, bit k: 0 N, 1 NE, 2 E, 3 SE, 4 S, 5 SW, 6 W, 7 NW (cyclic order).
// For every ring mask: the number b of pieces of (boundary of p) ∩ S — the boundary of the closed
// pixel is the cycle corner NW, edge N, corner NE, edge E, ...; an edge is covered by its edge
// neighbour, a corner by the diagonal neighbour or either adjacent edge neighbour — and one
// neighbour of each piece. The neighbours of one piece touch each other, so only one find() per
// piece is needed; a = number of distinct roots among them.
struct RingTable {
  uint8_t pieces[256];
  uint8_t rep[256][4];
};

constexpr RingTable make_ring_table() {
  RingTable t{};
  for (int m = 0; m < 256; ++m) {
    bool cov[8] = {};
    int rb[8] = {};
    for (int j = 0; j < 8; ++j) {
      if (j % 2 == 0) {
        const int d = (j + 7) % 8, e1 = (j + 6) % 8, e2 = j;
        if ((m >> d) & 1) {
          cov[j] = true;
          rb[j] = d;
        } else if ((m >> e1) & 1) {
          cov[j] = true;
          rb[j] = e1;
        } else if ((m >> e2) & 1) {
          cov[j] = true;
          rb[j] = e2;
        }
      } else if ((m >> (j - 1)) & 1) {
        cov[j] = true;
        rb[j] = j - 1;
      }
    }
    int start = -1;
    for (int j = 0; j < 8 && start < 0; ++j)
      if (!cov[j]) start = j;
    if (start < 0) {
      t.pieces[m] = 1;
      t.rep[m][0] = 0;
      continue;
    }
    int n = 0;
    for (int s = 1; s <= 8; ++s) {
      const int j = (start + s) % 8;
      if (cov[j] && !cov[(j + 7) % 8]) t.rep[m][n++] = uint8_t(rb[j]);
    }
    t.pieces[m] = uint8_t(n);
  }
  return t;
}

constexpr RingTable kRing = make_ring_table();

// 1 / (vb - va) for a non-F vertex b and an F vertex a (vb >= va). A tie can only be current
// while t == va == vb, where the expansion measure is skipped, so any finite value works.
inline double inv_gap(double d) noexcept { return d > 0 ? 1.0 / d : 0.0; }

inline void add(ContourSums* a, const ContourSums& b, double sign) noexcept {
  a->a0 += sign * b.a0;
  a->a1 += sign * b.a1;
  a->a2 += sign * b.a2;
  a->p0 += sign * b.p0;
  a->p1 += sign * b.p1;
}

inline float clamp_value(float v) noexcept {
  if (!(v == v)) return 1e7f;
  v = std::min(std::max(v, -1e7f), 1e7f);
  return v + 0.0f;  // -0 -> +0, so that equal values get equal keys
}

// Order-preserving map of a float to uint32 (radix key).
inline uint32_t float_key(float v) noexcept {
  uint32_t u;
  std::memcpy(&u, &v, 4);
  return (u & 0x80000000u) ? ~u : (u | 0x80000000u);
}

}  // namespace

namespace {

#if defined(__GNUC__)
#define AIRTREE_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define AIRTREE_ALWAYS_INLINE inline
#endif

}  // namespace

// A square's contribution to the contour sums (area and perimeter as functions of the level t)
// in configuration m (bit i: corner q_i in F), from its corner values q_i and the inverse gaps
// of its edges: e_i is inv_gap(v_nonF - v_F) of the edge q_i - q_(i+1 mod 4), meaningful only
// where that edge joins an F and a non-F vertex (the only edges a configuration uses).
// update_squares() computes each edge's gap once for the (up to) two squares and two
// configurations that use it; contribution() computes them for one square.

// One F vertex a with cycle neighbours b, d (not in F): triangle of legs s_b, s_d, both
// (t - va) k; the segment has a fixed direction, so its length is exactly linear in t.
AIRTREE_ALWAYS_INLINE void single_vertex_k(double va, double kb, double kd,
                                           ContourSums* c) noexcept {
  const double kk = kb * kd;
  const double s = std::sqrt(kb * kb + kd * kd);
  c->a2 = 0.5 * kk;
  c->a1 = -va * kk;
  c->a0 = 0.5 * va * va * kk;
  c->p1 = s;
  c->p0 = -va * s;
}

// Non-F vertex c whose cycle neighbours b, d are in F: the cut-off triangle (legs (vc - t) k)
// is subtracted from the square's area (sign -1) and its hypotenuse added to the perimeter.
AIRTREE_ALWAYS_INLINE void cut_corner_k(double vc, double kb, double kd, ContourSums* c) noexcept {
  const double kk = kb * kd;
  const double s = std::sqrt(kb * kb + kd * kd);
  c->a2 -= 0.5 * kk;
  c->a1 += vc * kk;
  c->a0 -= 0.5 * vc * vc * kk;
  c->p1 -= s;
  c->p0 += vc * s;
}

// F edge a-b; d is the other neighbour of a, c that of b. Area (s1 + s2) / 2 is linear; the
// segment (0, s1)-(1, s2) has length sqrt(1 + (s2 - s1)^2), replaced by its chord over the
// square's lifetime [max(va, vb), min(vc, vd)] (the only approximation of P).
AIRTREE_ALWAYS_INLINE void adjacent_pair_k(double va, double vb, double vc, double vd, double k1,
                                           double k2, ContourSums* c) noexcept {
  c->a1 = 0.5 * (k1 + k2);
  c->a0 = -0.5 * (k1 * va + k2 * vb);
  const double ts = std::max(va, vb), te = std::min(vc, vd);
  const double ds = k2 * (ts - vb) - k1 * (ts - va);
  const double ls = std::sqrt(1.0 + ds * ds);
  if (te > ts) {
    const double de = k2 * (te - vb) - k1 * (te - va);
    const double le = std::sqrt(1.0 + de * de);
    c->p1 = (le - ls) / (te - ts);
    c->p0 = ls - c->p1 * ts;
  } else {
    c->p0 = ls;
  }
}

AIRTREE_ALWAYS_INLINE ContourSums contribution_k(double q0, double q1, double q2, double q3,
                                                 double e0, double e1, double e2, double e3,
                                                 unsigned m) noexcept {
  ContourSums c;
  switch (m & 15u) {
    case 0:
      break;
    case 15:
      c.a0 = 1;
      break;
    case 1:
      single_vertex_k(q0, e0, e3, &c);
      break;
    case 2:
      single_vertex_k(q1, e1, e0, &c);
      break;
    case 4:
      single_vertex_k(q2, e2, e1, &c);
      break;
    case 8:
      single_vertex_k(q3, e3, e2, &c);
      break;
    case 14:
      c.a0 = 1;
      cut_corner_k(q0, e0, e3, &c);
      break;
    case 13:
      c.a0 = 1;
      cut_corner_k(q1, e1, e0, &c);
      break;
    case 11:
      c.a0 = 1;
      cut_corner_k(q2, e2, e1, &c);
      break;
    case 7:
      c.a0 = 1;
      cut_corner_k(q3, e3, e2, &c);
      break;
    case 3:
      adjacent_pair_k(q0, q1, q2, q3, e3, e1, &c);
      break;
    case 6:
      adjacent_pair_k(q1, q2, q3, q0, e0, e2, &c);
      break;
    case 12:
      adjacent_pair_k(q2, q3, q0, q1, e1, e3, &c);
      break;
    case 9:
      adjacent_pair_k(q3, q0, q1, q2, e2, e0, &c);
      break;
    case 5:
      c.a0 = 1;
      cut_corner_k(q1, e0, e1, &c);
      cut_corner_k(q3, e2, e3, &c);
      break;
    case 10:
      c.a0 = 1;
      cut_corner_k(q0, e0, e3, &c);
      cut_corner_k(q2, e1, e2, &c);
      break;
  }
  return c;
}

// The inverse gap of edge q_a - q_b in configuration m (bits ia, ib: a, b in F), 0 where the
// edge does not join an F and a non-F vertex.
AIRTREE_ALWAYS_INLINE double edge_gap(double qa, double qb, unsigned m, int ia, int ib) noexcept {
  const bool fa = (m >> ia) & 1u, fb = (m >> ib) & 1u;
  return fa == fb ? 0.0 : fa ? inv_gap(qb - qa) : inv_gap(qa - qb);
}

AIRTREE_ALWAYS_INLINE ContourSums contribution(double q0, double q1, double q2, double q3,
                                               unsigned m) noexcept {
  return contribution_k(q0, q1, q2, q3, edge_gap(q0, q1, m, 0, 1), edge_gap(q1, q2, m, 1, 2),
                        edge_gap(q2, q3, m, 2, 3), edge_gap(q3, q0, m, 3, 0), m);
}

// s -= the old configuration's contribution (if any), s += the new one's: the order of
// operations of the original add(&s, ., -1.0); add(&s, ., 1.0) (x + -1.0 * y is x - y exactly).
AIRTREE_ALWAYS_INLINE void replace_square(ContourSums* s, double q0, double q1, double q2,
                                          double q3, double e0, double e1, double e2, double e3,
                                          unsigned m_old, unsigned pbit) noexcept {
  if (m_old != 0) {
    const ContourSums o = contribution_k(q0, q1, q2, q3, e0, e1, e2, e3, m_old);
    s->a0 -= o.a0;
    s->a1 -= o.a1;
    s->a2 -= o.a2;
    s->p0 -= o.p0;
    s->p1 -= o.p1;
  }
  const ContourSums n = contribution_k(q0, q1, q2, q3, e0, e1, e2, e3, m_old | pbit);
  s->a0 += n.a0;
  s->a1 += n.a1;
  s->a2 += n.a2;
  s->p0 += n.p0;
  s->p1 += n.p1;
}

ContourSums square_contribution(const float v[4], unsigned m) noexcept {
  return contribution(v[0], v[1], v[2], v[3], m);
}

size_t SliceTopology::scratch_bytes(int width, int height) noexcept {
  const size_t n = size_t(width) * size_t(height);
  const size_t padded = size_t(width + 2) * size_t(height + 2);
  const size_t comps = size_t((width + 1) / 2) * size_t((height + 1) / 2) + 1;
  return padded * 12 + n * 16 + comps * sizeof(Comp) + (n + 65537) * 4 + 4096;
}

void SliceTopology::reset(const float* pixels, int width, int height, float sort_limit) {
  width_ = width;
  height_ = height;
  pw_ = width + 2;
  inv_pw_ = 1.0 / double(pw_);
  const int32_t off[8] = {-pw_, -pw_ + 1, 1, pw_ + 1, pw_, pw_ - 1, -1, -pw_ - 1};
  std::memcpy(off_, off, sizeof(off_));
  inserted_ = 0;
  max_size_ = 0;
  const size_t padded = size_t(width + 2) * size_t(height + 2);
  val_.assign(padded, 0.0f);
  par_.assign(padded, kNotIn);
  next_.resize(padded);
  rebuilt_pixels_ = 0;
  for (int y = 0; y < height; ++y) {
    const float* row = pixels + size_t(y) * size_t(width);
    float* dst = val_.data() + size_t(y + 1) * size_t(pw_) + 1;
    for (int x = 0; x < width; ++x) dst[x] = clamp_value(row[x]);
  }
  comps_.clear();
  // At most one live component per 2x2 block (independent sets of the king graph), so this
  // capacity is never exceeded and references into comps_ stay valid during an insertion.
  comps_.reserve(size_t((width + 1) / 2) * size_t((height + 1) / 2) + 1);
  free_comps_.clear();
  sort_pixels(sort_limit);
}

// The pixels <= sort_limit, sorted by (value, index). Integral values of a small range (int16 CT
// without equalization) use one counting pass; otherwise an LSD radix sort on the float's
// order-preserving bits minus those of the smallest value, in as few passes of at most 12 bits
// as the span of the keys needs (two for the equalized -1024 .. -400 HU of a stopped sweep,
// whose keys span about 2^23.5, three for a full sweep across 0). Both are stable over the
// row-major initial order, which gives the tie rule.
void SliceTopology::sort_pixels(float sort_limit) {
  order_.clear();
  const size_t n = pixel_count();
  if (n == 0) return;
  float lo = std::numeric_limits<float>::max(), hi = -lo;
  bool integral = true;
  size_t m = 0;  // pixels to sort
  for (int y = 0; y < height_; ++y) {
    const float* row = val_.data() + size_t(y + 1) * size_t(pw_) + 1;
    for (int x = 0; x < width_; ++x) {
      const float v = row[x];
      if (v > sort_limit) continue;
      ++m;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
      integral &= (float(int32_t(v)) == v);  // |v| <= 1e7 after clamping
    }
  }
  order_.resize(m);
  if (m == 0) return;
  if (integral && double(hi) - double(lo) <= double(m) + 65536.0) {
    const size_t range = size_t(hi - lo) + 1;
    hist_.assign(range + 1, 0);
    for (int y = 0; y < height_; ++y) {
      const float* row = val_.data() + size_t(y + 1) * size_t(pw_) + 1;
      for (int x = 0; x < width_; ++x)
        if (!(row[x] > sort_limit)) ++hist_[size_t(row[x] - lo) + 1];
    }
    for (size_t i = 1; i <= range; ++i) hist_[i] += hist_[i - 1];
    for (int y = 0; y < height_; ++y) {
      const uint32_t base = uint32_t(y + 1) * uint32_t(pw_) + 1;
      const float* row = val_.data() + base;
      for (int x = 0; x < width_; ++x)
        if (!(row[x] > sort_limit)) order_[hist_[size_t(row[x] - lo)]++] = base + uint32_t(x);
    }
    return;
  }
  const uint32_t k0 = float_key(lo), span = float_key(hi) - k0;
  int bits = 0;
  while (bits < 32 && (span >> bits) != 0) ++bits;
  const int passes = (bits + 11) / 12;
  if (passes == 0) {  // all values equal: row-major order
    size_t i = 0;
    for (int y = 0; y < height_; ++y) {
      const uint32_t base = uint32_t(y + 1) * uint32_t(pw_) + 1;
      const float* row = val_.data() + base;
      for (int x = 0; x < width_; ++x)
        if (!(row[x] > sort_limit)) order_[i++] = base + uint32_t(x);
    }
    return;
  }
  const int digit = (bits + passes - 1) / passes;  // <= 12
  const uint32_t radix = uint32_t(1) << digit, dmask = radix - 1;
  keys_.resize(m);
  keys_tmp_.resize(m);
  order_tmp_.resize(m);
  hist_.assign(size_t(passes) * radix, 0);
  uint32_t* h = hist_.data();
  size_t i = 0;
  for (int y = 0; y < height_; ++y) {
    const uint32_t base = uint32_t(y + 1) * uint32_t(pw_) + 1;
    const float* row = val_.data() + base;
    for (int x = 0; x < width_; ++x) {
      if (row[x] > sort_limit) continue;
      const uint32_t k = float_key(row[x]) - k0;
      keys_[i] = k;
      order_[i] = base + uint32_t(x);
      ++i;
      for (int d = 0; d < passes; ++d) ++h[size_t(d) * radix + ((k >> (digit * d)) & dmask)];
    }
  }
  for (int d = 0; d < passes; ++d) {
    const int shift = digit * d;
    uint32_t* hd = h + size_t(d) * radix;
    if (hd[(keys_[0] >> shift) & dmask] == m) continue;
    uint32_t sum = 0;
    for (uint32_t b = 0; b < radix; ++b) {
      const uint32_t c = hd[b];
      hd[b] = sum;
      sum += c;
    }
    for (size_t j = 0; j < m; ++j) {
      const uint32_t k = keys_[j];
      const uint32_t dst = hd[(k >> shift) & dmask]++;
      keys_tmp_[dst] = k;
      order_tmp_[dst] = order_[j];
    }
    keys_.swap(keys_tmp_);
    order_.swap(order_tmp_);
  }
}

uint32_t SliceTopology::pixel_at_rank(size_t r) const noexcept {
  const uint32_t p = order_[r];
  const uint32_t y = p / uint32_t(pw_);
  return (y - 1) * uint32_t(width_) + (p - y * uint32_t(pw_) - 1);
}

AIRTREE_ALWAYS_INLINE uint32_t SliceTopology::find(uint32_t x) noexcept {
  int32_t* par = par_.data();
  // Path halving.
  for (;;) {
    const int32_t p = par[x];
    if (p < 0) return x;
    const int32_t g = par[p];
    if (g < 0) return uint32_t(p);
    par[x] = g;
    x = uint32_t(g);
  }
}

void SliceTopology::emit(const Comp& c, float airway_upper, std::vector<SliceCorePoint>* out) {
  if (!c.measured || !(c.minv <= airway_upper)) return;
  SliceCorePoint q;
  q.u = c.mu;
  q.v = c.mv;
  q.uncertainty = c.rmin;
  q.threshold = c.rt;
  q.size = c.msize;
  out->push_back(q);
}

// The 4 grid squares having p as a vertex change configuration when p joins F; all their S
// vertices are in F (any two vertices of a square are 8-adjacent).
void SliceTopology::update_squares(uint32_t p, unsigned mask, Comp& c) noexcept {
  const float* V = val_.data();
  const int pw = pw_;
  // p and its ring N, NE, E, SE, S, SW, W, NW (ring bit j of mask: n[j] in F).
  const double vp = V[p];
  const double n[8] = {V[p - pw], V[p - pw + 1], V[p + 1], V[p + pw + 1],
                       V[p + pw], V[p + pw - 1], V[p - 1], V[p - pw - 1]};
  // The 12 edges of the 4 squares, each gap taken from its F end to its non-F end. Inner edges
  // p - n[2j] (k[j]; N, E, S, W): F-to-non-F before p joins iff n[2j] is in F (then from n[2j]
  // to p), after iff it is not (then from p); either way one value, shared by two squares.
  // Outer edges n[j] - n[j+1] (k[4 + j]): their ends do not change, so one value serves both
  // configurations of their square (unused when both ends agree).
  double d[12];
  for (int j = 0; j < 4; ++j) d[j] = ((mask >> (2 * j)) & 1u) ? vp - n[2 * j] : n[2 * j] - vp;
  for (int j = 0; j < 8; ++j) {
    const double a = n[j], b = n[(j + 1) & 7];
    d[4 + j] = ((mask >> j) & 1u) ? b - a : a - b;
  }
  double k[12];
  for (int e = 0; e < 12; ++e) k[e] = inv_gap(d[e]);
  const unsigned bN = mask & 1u, bNE = (mask >> 1) & 1u, bE = (mask >> 2) & 1u,
                 bSE = (mask >> 3) & 1u, bS = (mask >> 4) & 1u, bSW = (mask >> 5) & 1u,
                 bW = (mask >> 6) & 1u, bNW = (mask >> 7) & 1u;
  ContourSums s{c.a0, c.a1, c.a2, c.p0, c.p1};
  // Vertices in cyclic order TL, TR, BR, BL; edge i joins vertex i and i + 1.
  replace_square(&s, n[7], n[0], vp, n[6], k[11], k[0], k[3], k[10], bNW | (bN << 1) | (bW << 3),
                 4u);
  replace_square(&s, n[0], n[1], n[2], vp, k[4], k[5], k[1], k[0], bN | (bNE << 1) | (bE << 2), 8u);
  replace_square(&s, vp, n[2], n[3], n[4], k[1], k[6], k[7], k[2],
                 (bE << 1) | (bSE << 2) | (bS << 3), 1u);
  replace_square(&s, n[6], vp, n[4], n[5], k[3], k[2], k[8], k[9], bW | (bS << 2) | (bSW << 3), 2u);
  c.a0 = s.a0;
  c.a1 = s.a1;
  c.a2 = s.a2;
  c.p0 = s.p0;
  c.p1 = s.p1;
}

// Contour sums of an untracked component from scratch, at the current S: every square with an
// S vertex is counted once, by its S vertex inserted last (largest (value, index)), which is in
// the component (all S vertices of a square are 8-adjacent).
void SliceTopology::rebuild_sums(Comp& c) noexcept {
  const float* V = val_.data();
  const int32_t* par = par_.data();
  const int32_t pw = pw_;
  ContourSums s;
  // Top-left corner offset of the 4 squares around q, relative to q.
  const int32_t tl[4] = {-pw - 1, -pw, -1, 0};
  uint32_t n = 0;
  for (uint32_t q = c.head;; q = next_[q]) {
    ++n;
    const float vq = V[q];
    for (int k = 0; k < 4; ++k) {
      const uint32_t t0 = uint32_t(int32_t(q) + tl[k]);
      // Cyclic order TL, TR, BR, BL.
      const uint32_t vx[4] = {t0, t0 + 1, t0 + uint32_t(pw) + 1, t0 + uint32_t(pw)};
      unsigned m = 0;
      bool last = true;
      for (int j = 0; j < 4; ++j) {
        const uint32_t r = vx[j];
        if (par[r] == kNotIn) continue;
        m |= 1u << j;
        last &= r == q || V[r] < vq || (V[r] == vq && r < q);
      }
      if (last) add(&s, contribution(V[vx[0]], V[vx[1]], V[vx[2]], V[vx[3]], m), 1.0);
    }
    if (q == c.tail) break;
  }
  rebuilt_pixels_ += n;
  c.a0 = s.a0;
  c.a1 = s.a1;
  c.a2 = s.a2;
  c.p0 = s.p0;
  c.p1 = s.p1;
}

void SliceTopology::insert_pixel(uint32_t p, float airway_upper, std::vector<SliceCorePoint>* out) {
  int32_t* par = par_.data();
  const int pw = pw_;
  const int32_t* off = off_;
  const int32_t* q = par + p;
  const unsigned mask = unsigned(q[-pw] != kNotIn) | (unsigned(q[-pw + 1] != kNotIn) << 1) |
                        (unsigned(q[1] != kNotIn) << 2) | (unsigned(q[pw + 1] != kNotIn) << 3) |
                        (unsigned(q[pw] != kNotIn) << 4) | (unsigned(q[pw - 1] != kNotIn) << 5) |
                        (unsigned(q[-1] != kNotIn) << 6) | (unsigned(q[-pw - 1] != kNotIn) << 7);
  const uint32_t y1 = uint32_t((double(p) + 0.5) * inv_pw_);
  const int x = int(p - y1 * uint32_t(pw)) - 1, y = int(y1) - 1;
  const bool pix_border = x == 0 || y == 0 || x == width_ - 1 || y == height_ - 1;
  const float v = val_[p];

  if (mask == 0) {  // a new component, no holes
    int32_t ci;
    if (!free_comps_.empty()) {
      ci = free_comps_.back();
      free_comps_.pop_back();
    } else {
      ci = int32_t(comps_.size());
      comps_.emplace_back();
    }
    Comp& c = comps_[size_t(ci)];
    c = Comp{};
    c.su = x;
    c.sv = y;
    c.size = 1;
    c.holes = 0;
    c.tlast = v;
    c.minv = v;
    c.rmin = std::numeric_limits<float>::infinity();
    c.border = pix_border;
    c.measured = 0;
    // A component whose minimum is above airway_upper cannot emit; its sums are only needed
    // if it merges into one that can, and are then rebuilt from its pixel list (each pixel at
    // most once, since tracked stays tracked until the boundary flag).
    c.tracked = !pix_border && v <= airway_upper;
    par[p] = -ci - 2;
    if (c.tracked) {
      update_squares(p, 0, c);
    } else if (!pix_border) {
      c.head = c.tail = p;
    }
    return;
  }

  const int b = kRing.pieces[mask];
  uint32_t roots[4] = {0, 0, 0, 0};
  int a = 0;
  for (int i = 0; i < b; ++i) {
    const uint32_t r = find(uint32_t(int64_t(p) + off[kRing.rep[mask][i]]));
    bool dup = false;
    for (int j = 0; j < a; ++j) dup |= roots[j] == r;
    if (!dup) roots[a++] = r;
  }
  // The parts' records, looked up once (par_ and comps_ do not move during an insertion).
  Comp* parts[4] = {nullptr, nullptr, nullptr, nullptr};
  for (int i = 0; i < a; ++i) parts[i] = &comp_at_root(roots[i]);
  int bi = 0;
  for (int i = 1; i < a; ++i)
    if (parts[i]->size > parts[bi]->size) bi = i;
  std::swap(roots[0], roots[bi]);
  std::swap(parts[0], parts[bi]);
  Comp& base = *parts[0];
  int holes_sum = 0;
  uint64_t size_new = 1;
  bool border_any = pix_border, tracked_any = false;
  for (int i = 0; i < a; ++i) {
    const Comp& c = *parts[i];
    holes_sum += c.holes;
    size_new += c.size;
    border_any |= c.border != 0;
    tracked_any |= c.tracked != 0;
  }
  const bool full4 = (mask & 0x55u) == 0x55u;  // all 4 edge neighbours in S: a hole closes
  const int holes_new = full4 ? base.holes - 1 : holes_sum + b - a;

  if (a == 1 && holes_new == base.holes && border_any == (base.border != 0)) {
    // F grows without a topological event: the expansion measure (1), with the contour sums
    // before p joins (F's squares keep their configuration on [t1, t2)). Since A is quadratic,
    // (A(t2) - A(t1)) / (t2 - t1) = A'((t1 + t2) / 2) exactly.
    if (base.holes == 0 && base.tracked && v > base.tlast) {
      const double T = 0.5 * (double(base.tlast) + double(v));
      const double da = base.a1 + 2.0 * base.a2 * T;
      const double per = base.p0 + base.p1 * T;
      if (per > 0) {
        const double r = da / per;
        if (std::isfinite(r) && (!base.measured || r < double(base.rmin))) {
          base.rmin = float(r);
          base.rt = float(T);
          base.mu = float(base.su / double(base.size));
          base.mv = float(base.sv / double(base.size));
          base.msize = base.size;
          base.measured = 1;
        }
      }
    }
  } else {
    // A topological event ends the life of every admissible component involved; the result
    // starts tracking afresh.
    for (int i = 0; i < a; ++i) {
      const Comp& c = *parts[i];
      if (c.holes == 0 && !c.border) emit(c, airway_upper, out);
    }
    base.measured = 0;
    base.rmin = std::numeric_limits<float>::infinity();
  }
  // Too large (run()'s max_size): the result can never yield an admitted point, since every
  // later measurement has M's size >= size_new, and so can nothing it merges into. Unless a
  // measurement of admitted size is pending (a growth step without event may still undercut
  // it), it stops being tracked for good: no contour sums, no measure, no pixel list.
  const bool too_large =
      max_size_ > 0 && size_new > max_size_ && !(base.measured && base.msize <= max_size_);
  // Tracked iff !border, min <= airway_upper and not too large; the new pixel is not below the
  // minimum, and a too-large part makes the result too large.
  const bool tracked_new = !border_any && tracked_any && !too_large;

  if (tracked_new) {
    for (int i = 0; i < a; ++i) {
      Comp& c = *parts[i];
      if (!c.tracked) rebuild_sums(c);
    }
  } else if (!border_any && !too_large) {
    // All parts untracked, without the boundary flag and not too large (so all have a pixel
    // list): concatenate their lists, then p.
    for (int i = 1; i < a; ++i) {
      const Comp& c = *parts[i];
      next_[base.tail] = c.head;
      base.tail = c.tail;
    }
    next_[base.tail] = p;
    base.tail = p;
  }
  for (int i = 1; i < a; ++i) {
    const Comp& c = *parts[i];
    base.a0 += c.a0;
    base.a1 += c.a1;
    base.a2 += c.a2;
    base.p0 += c.p0;
    base.p1 += c.p1;
    base.su += c.su;
    base.sv += c.sv;
    base.size += c.size;
    base.minv = std::min(base.minv, c.minv);
    free_comps_.push_back(-par[roots[i]] - 2);
    par[roots[i]] = int32_t(roots[0]);
  }
  par[p] = int32_t(roots[0]);
  base.size += 1;
  base.su += x;
  base.sv += y;
  base.tlast = v;
  base.holes = holes_new;
  base.border = border_any;
  base.tracked = tracked_new;
  if (tracked_new) update_squares(p, mask, base);
}

void SliceTopology::insert_next(float airway_upper, std::vector<SliceCorePoint>* out) {
  if (inserted_ < order_.size()) insert_pixel(order_[inserted_++], airway_upper, out);
}

void SliceTopology::run(float airway_upper, std::vector<SliceCorePoint>* out, float stop_above,
                        uint32_t max_size) {
  max_size_ = max_size;
  // The last pixel joins everything into one component with the boundary flag, so every
  // admissible component has ended (and been emitted) by then: nothing to flush.
  const size_t n = order_.size();
  const uint32_t* ord = order_.data();
  const float* V = val_.data();
  size_t r = inserted_;
  for (; r < n; ++r) {
    const uint32_t p = ord[r];
    if (V[p] > stop_above) break;  // order_ holds padded indices
    insert_pixel(p, airway_upper, out);
  }
  inserted_ = r;
  if (r == pixel_count()) return;
  // Stopped early: the components still admissible end here, each once (emit() ignores a
  // component that is no longer measured), in the order their pixels were inserted.
  for (size_t q = 0; q < r; ++q) {
    Comp& c = comp_at_root(find(ord[q]));
    if (c.holes != 0 || c.border) continue;
    emit(c, airway_upper, out);
    c.measured = 0;
  }
}

uint32_t SliceTopology::root_of(uint32_t pixel) { return find(pad(pixel)); }
int SliceTopology::holes(uint32_t pixel) { return comp_at_root(root_of(pixel)).holes; }
bool SliceTopology::touches_border(uint32_t pixel) {
  return comp_at_root(root_of(pixel)).border != 0;
}
bool SliceTopology::tracked(uint32_t pixel) { return comp_at_root(root_of(pixel)).tracked != 0; }
uint32_t SliceTopology::size(uint32_t pixel) { return comp_at_root(root_of(pixel)).size; }
double SliceTopology::area(uint32_t pixel, double t) {
  const Comp& c = comp_at_root(root_of(pixel));
  return c.a0 + c.a1 * t + c.a2 * t * t;
}
double SliceTopology::perimeter(uint32_t pixel, double t) {
  const Comp& c = comp_at_root(root_of(pixel));
  return c.p0 + c.p1 * t;
}

}  // namespace detail
}  // namespace airtree
