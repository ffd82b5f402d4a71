// Eq. 5 of the paper, the one place it is written: the engine's effective
// throttle sigma(xi) = (e^(ke xi) - 1) / (e^ke - 1) of the throttle state xi,
// its slope and its inverse. Every user (the NMPC model and its Jacobians,
// the EKF's actuator model, the plant, the Python validation) calls these.
//
// Clamping, the same everywhere: sigma is floored at 0 (an engine gives no
// negative thrust; below xi = 0 the slope is 0), and the inverse takes sigma
// within [0, 1] (the hover trim of a vehicle too heavy to hover is full
// throttle). Templated on the scalar so that forward-mode AD differentiates it.
#pragma once
#include <algorithm>
#include <cmath>
#include <type_traits>

namespace vtvl {

// sigma(xi) of eq. 5 for the exponent ke [-], floored at 0.
template <class S>
S effective_throttle(double ke, const S& xi) {
  using std::exp;
  S sigma = (exp(S(ke) * xi) - S(1)) / S(std::exp(ke) - 1.0);
  if constexpr (std::is_same_v<S, double>) {
    return sigma < 0.0 ? 0.0 : sigma;
  } else {
    if (sigma < 0.0) sigma = sigma * 0.0;  // keeps the derivative vector's size, all zero
    return sigma;
  }
}

// d sigma / d xi = ke e^(ke xi) / (e^ke - 1) from xi = 0 on; 0 below (the floor).
inline double effective_throttle_slope(double ke, double xi) {
  const double ex = std::exp(ke * xi);
  if (ex - 1.0 < 0) return 0.0;
  return ke * ex / (std::exp(ke) - 1.0);
}

// The throttle state xi with sigma(xi) = sigma, sigma taken within [0, 1].
inline double throttle_state_for(double ke, double sigma) {
  return std::log1p(std::clamp(sigma, 0.0, 1.0) * (std::exp(ke) - 1.0)) / ke;
}

}  // namespace vtvl
