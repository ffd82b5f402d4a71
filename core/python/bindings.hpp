// Registration functions of the nanobind extension vtvl._core, one per area.
#pragma once
#include <nanobind/nanobind.h>

#include <Eigen/Dense>
#include <vector>

#include <cstdint>
#include <string>

#include "vtvl/closed_loop.hpp"
#include "vtvl/plant.hpp"

namespace vtvl_py {

// Row-major dynamic matrix: numpy's C order, one row per sample.
using RowMatX = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Sensor samples as {kind: (n, 1 + width) array of time and values}, the
// layout vtvl.plant.sensor_frame reads (imu 6, attitude 4, position 6,
// encoder 3, load_cell 1).
nanobind::dict sensors_to_dict(const std::vector<vtvl::SensorSample>& samples);

// An option of a Python dict, when present.
template <class T>
void read_option(const nanobind::dict& opt, const char* key, T& dst) {
  if (opt.contains(key)) dst = nanobind::cast<T>(opt[key]);
}

// The closed-loop configuration of simulate_closed_loop's arguments (bind_sim.cpp); `c` gets the case's changes.
vtvl::ClosedLoopConfig closed_loop_config(const vtvl::VehicleParams& v, vtvl::ControllerParams& c,
                                          const vtvl::ScenarioParams& s, const std::string& plant,
                                          const std::string& controller, const std::string& estimator,
                                          const std::string& nmpc_method, double compute_delay_s, bool measured_delay,
                                          bool draw_cg_offset, const nanobind::dict& plant_options,
                                          const std::string& scenario_case);
// One flight's result as simulate_closed_loop returns it.
nanobind::dict closed_loop_result_dict(const vtvl::ClosedLoopResult& r, std::uint64_t seed, bool keep_sensors);

void bind_model(nanobind::module_& m);  // vehicle files, mass properties, f, Jacobians, open-loop sim
void bind_qp(nanobind::module_& m);     // the sparse interior-point QP solver
void bind_env(nanobind::module_& m);    // WGS-84, gravity, ISA, MIL-F-8785C wind
void bind_nmpc(nanobind::module_& m);   // the SQP NMPC
void bind_plant(nanobind::module_& m);  // the high-fidelity plant
void bind_sim(nanobind::module_& m);    // the closed loop and Monte Carlo batches
void bind_ekf(nanobind::module_& m);    // the EKF over recorded sensor samples
void bind_sil(nanobind::module_& m);    // the plant of software in the loop (over LCM)
}  // namespace vtvl_py
