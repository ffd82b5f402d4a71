// Independent seeds for the random streams of one run (splitmix64), so one
// run seed drives wind, each sensor and the Monte Carlo draws without overlap.
#pragma once
#include <cstdint>

namespace vtvl {

inline std::uint64_t split_seed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace vtvl
