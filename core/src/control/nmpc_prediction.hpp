// The NMPC prediction over one sample: RK4 of the prediction model and the
// exact derivatives of the RK4 map (internal differentiation through the
// stages). Allocation-free.
#pragma once
#include "vtvl/model.hpp"

namespace vtvl::nmpc {

using Sens = Eigen::Matrix<double, kNx, kNx + kNu>;  // [dF/dx dF/du]

// The prediction model at fixed mass properties, integrated over one sample.
struct Prediction {
  const VehicleModel* model = nullptr;  // prediction model (no drag)
  MassProperties mp;                    // held over the horizon
  Environment env;                      // calm air (unused without drag)
  double sample_time_s = 0.1;           // Ts [s]
  int substeps = 4;                     // RK4 substeps per sample

  // x_next = F(x, u).
  void simulate(const State& x, const Input& u, State& x_next) const;
  // x_next = F(x, u) and S = [dF/dx dF/du].
  void simulate_with_sensitivity(const State& x, const Input& u, State& x_next, Sens& S) const;
};

}  // namespace vtvl::nmpc
