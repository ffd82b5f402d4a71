// Placeholder removed when the EKF adapter lands (estimation/ekf_adapter.cpp).
#include "vtvl/closed_loop.hpp"
#include "vtvl/errors.hpp"

namespace vtvl {
std::unique_ptr<Estimator> make_ekf_estimator(const VehicleParams&, const ControllerParams&, const Plant&) {
  throw InputError("", "estimator", "the EKF estimator is not available in this build; use \"truth\"");
}
}  // namespace vtvl
