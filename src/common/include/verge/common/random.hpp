// Deterministic randomness: every random choice in verge takes a seed and draws from an
// Rng made from it. The same seed gives the same sequence on the same build.
#pragma once

#include <cstdint>
#include <random>

namespace verge {

using Rng = std::mt19937_64;

// A child seed for stream `stream` of `seed`, so that independent parts (left camera
// noise, right camera noise, trial k) get independent, reproducible streams.
inline std::uint64_t DeriveSeed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Standard normal via Box-Muller on the raw engine output (std::normal_distribution is
// implementation-defined; this is bit-reproducible wherever Rng is).
double StandardNormal(Rng& rng);
// Uniform in [lo, hi).
double Uniform(Rng& rng, double lo, double hi);

}  // namespace verge
