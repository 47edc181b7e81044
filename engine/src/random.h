// airtree — a small seedable random generator (header only, no global state).
//
// DESIGN "Randomness and threads": every item (point, ray set) gets its own generator seeded from
// (stage seed, item index), so results depend only on the seed, never on the thread count or the
// order in which workers pick items. The generator is splitmix64 (Steele, Lea, Flood 2014): one
// 64-bit state, passes BigCrush, and any seed (including 0) is fine.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>

namespace airtree {

class Rng {
 public:
  // A generator for item `stream` of a stage seeded with `seed`. Distinct (seed, stream) pairs
  // give unrelated sequences: the pair is mixed through two rounds of the splitmix finaliser.
  explicit Rng(uint64_t seed, uint64_t stream = 0) noexcept
      : state_(mix(mix(seed ^ 0x6a09e667f3bcc909ull) + stream * 0x9e3779b97f4a7c15ull)) {}

  // Next 64 uniformly distributed bits.
  uint64_t next_u64() noexcept {
    uint64_t z = (state_ += 0x9e3779b97f4a7c15ull);
    return mix_state(z);
  }
  // Uniform double in [0, 1) with 53 random bits.
  double uniform() noexcept { return double(next_u64() >> 11) * 0x1.0p-53; }

  // Uniform unit vector on the sphere (Marsaglia 1972: rejection from the unit disk, then an
  // exact area-preserving lift). Always writes a vector of length 1 up to rounding.
  void unit_vector(double out[3]) noexcept {
    for (;;) {
      const double u = 2.0 * uniform() - 1.0, v = 2.0 * uniform() - 1.0;
      const double s = u * u + v * v;
      if (s >= 1.0 || s == 0.0) continue;
      const double f = 2.0 * std::sqrt(1.0 - s);
      out[0] = u * f;
      out[1] = v * f;
      out[2] = 1.0 - 2.0 * s;
      return;
    }
  }

  // Uniform random rotation (Shoemake, "Uniform random rotations", Graphics Gems III, 1992: a
  // unit quaternion from three uniforms), as a row-major 3x3 matrix.
  void rotation(double r[9]) noexcept {
    const double u1 = uniform(), u2 = 2.0 * kPi_ * uniform(), u3 = 2.0 * kPi_ * uniform();
    const double a = std::sqrt(1.0 - u1), b = std::sqrt(u1);
    const double w = a * std::sin(u2), x = a * std::cos(u2), y = b * std::sin(u3),
                 z = b * std::cos(u3);
    r[0] = 1 - 2 * (y * y + z * z), r[1] = 2 * (x * y - z * w), r[2] = 2 * (x * z + y * w);
    r[3] = 2 * (x * y + z * w), r[4] = 1 - 2 * (x * x + z * z), r[5] = 2 * (y * z - x * w);
    r[6] = 2 * (x * z - y * w), r[7] = 2 * (y * z + x * w), r[8] = 1 - 2 * (x * x + y * y);
  }

  // splitmix64 finaliser (a bijection on 64-bit words).
  static uint64_t mix(uint64_t z) noexcept { return mix_state(z + 0x9e3779b97f4a7c15ull); }

 private:
  static constexpr double kPi_ = 3.14159265358979323846;
  static uint64_t mix_state(uint64_t z) noexcept {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  uint64_t state_;
};

// Point i of n on the spherical Fibonacci lattice (Gonzalez, "Measurement of areas on a sphere
// using Fibonacci and latitude-longitude lattices", Math. Geosci. 42, 2010): n directions of
// nearly equal spacing, each the centre of a band of equal area, so the lattice is a stratified
// sample of the uniform distribution on the sphere.
inline void fibonacci_direction(size_t i, size_t n, double out[3]) noexcept {
  const double golden_angle = 2.39996322972865332;  // pi * (3 - sqrt 5)
  const double z = 1.0 - (2.0 * double(i) + 1.0) / double(n);
  const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
  const double phi = golden_angle * double(i);
  out[0] = rho * std::cos(phi);
  out[1] = rho * std::sin(phi);
  out[2] = z;
}

}  // namespace airtree
