// NMPC settings: defaults, validation, conversion from the controller file,
// and the names of the enums.
#include <cmath>
#include <string>

#include "vtvl/errors.hpp"
#include "vtvl/model.hpp"
#include "vtvl/nmpc.hpp"

namespace vtvl {

namespace {

[[noreturn]] void bad(const std::string& field, const std::string& msg) {
  throw InputError("<nmpc settings>", field, msg);
}

void require_finite_positive(const Eigen::Ref<const VecX>& v, const std::string& field, bool allow_zero) {
  for (int i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v(i)) || v(i) < 0 || (!allow_zero && v(i) == 0))
      bad(field, allow_zero ? "must be finite and >= 0" : "must be finite and > 0");
  }
}

}  // namespace

const char* to_string(NmpcMethod m) {
  switch (m) {
    case NmpcMethod::sqp: return "sqp";
    case NmpcMethod::rti: return "rti";
  }
  return "unknown";
}

const char* to_string(NmpcQpFormulation f) {
  switch (f) {
    case NmpcQpFormulation::condensed: return "condensed";
    case NmpcQpFormulation::sparse: return "sparse";
  }
  return "unknown";
}

const char* to_string(NmpcStatus s) {
  switch (s) {
    case NmpcStatus::solved: return "solved";
    case NmpcStatus::max_iterations: return "max_iterations";
    case NmpcStatus::time_limit: return "time_limit";
    case NmpcStatus::rti_step: return "rti_step";
    case NmpcStatus::qp_failed: return "qp_failed";
    case NmpcStatus::invalid_input: return "invalid_input";
    case NmpcStatus::not_setup: return "not_setup";
  }
  return "unknown";
}

bool is_optimized(NmpcStatus s) {
  return s == NmpcStatus::solved || s == NmpcStatus::max_iterations || s == NmpcStatus::time_limit ||
         s == NmpcStatus::rti_step;
}

const char* to_string(NmpcCommandSource s) {
  switch (s) {
    case NmpcCommandSource::optimized: return "optimized";
    case NmpcCommandSource::shifted_plan: return "shifted_plan";
    case NmpcCommandSource::hover_trim: return "hover_trim";
  }
  return "unknown";
}

QpSettings NmpcSettings::default_qp_settings() {
  QpSettings q;
  q.eps_abs = 1e-9;  // the NLP KKT residual (1e-6) is measured with the QP's multipliers
  q.max_iter = 100;
  // Ruiz scaling of the shooting QP (zero Hessian on the unweighted states)
  // leaves the regularised sparse LDL' near breakdown: without it the IPM
  // converges in fewer iterations and never failed on the closed loops tried.
  q.scaling_iter = 0;
  return q;
}

void NmpcSettings::validate() const {
  if (!std::isfinite(sample_time_s) || sample_time_s <= 0) bad("sample_time_s", "must be finite and > 0");
  if (horizon < 1 || horizon > 1000) bad("prediction_horizon", "must be in [1, 1000]");
  if (control_horizon_blocks.empty()) bad("control_horizon_blocks", "must have at least one block");
  int sum = 0;
  for (size_t i = 0; i < control_horizon_blocks.size(); ++i) {
    if (control_horizon_blocks[i] < 1)
      bad("control_horizon_blocks[" + std::to_string(i) + "]", "block lengths must be >= 1");
    sum += control_horizon_blocks[i];
  }
  if (sum > horizon) bad("control_horizon_blocks", "blocks sum to more than the prediction horizon");
  require_finite_positive(weights.omega, "weights.output.omega", true);
  require_finite_positive(weights.position, "weights.output.position", true);
  require_finite_positive(weights.velocity, "weights.output.velocity", true);
  require_finite_positive(weights.input_gimbal, "weights.input.gimbal", true);
  require_finite_positive(Eigen::Matrix<double, 1, 1>(weights.input_throttle), "weights.input.throttle", true);
  require_finite_positive(weights.rate_gimbal, "weights.input_rate.gimbal", true);
  require_finite_positive(Eigen::Matrix<double, 1, 1>(weights.rate_throttle), "weights.input_rate.throttle", true);
  require_finite_positive(Eigen::Matrix<double, 1, 1>(weights.slack), "weights.slack", false);
  // The reduced Hessian must be positive definite: every free move needs weight.
  for (int i = 0; i < 3; ++i)
    if (weights.input_gimbal(i) + weights.rate_gimbal(i) <= 0)
      bad("weights.input.gimbal", "input and input-rate weight of a gimbal axis cannot both be zero");
  if (weights.input_throttle + weights.rate_throttle <= 0)
    bad("weights.input.throttle", "input and input-rate weight of the throttle cannot both be zero");
  require_finite_positive(omega_abs_max_rad_s, "output_constraints_soft.omega_abs_max", false);
  if (!std::isfinite(position_down_max_m)) bad("output_constraints_soft.position_down_max_m", "must be finite");
  require_finite_positive(velocity_horizontal_abs_max_m_s, "output_constraints_soft.velocity_horizontal_abs_max_m_s",
                          false);
  require_finite_positive(gimbal_abs_max_rad, "input_constraints.gimbal_abs_max", false);
  if (!std::isfinite(throttle_min) || !std::isfinite(throttle_max) || throttle_min < 0 || throttle_max > 1 ||
      throttle_min >= throttle_max)
    bad("input_constraints.throttle_min_fraction_of_max", "need 0 <= throttle_min < throttle_max <= 1");
  require_finite_positive(gimbal_rate_abs_max_rad_s, "input_rate_constraints.gimbal_abs_max", false);
  if (!std::isfinite(prediction_gravity_m_s2) || prediction_gravity_m_s2 <= 0)
    bad("prediction_gravity_m_s2", "must be finite and > 0");
  if (rk4_substeps < 1 || rk4_substeps > 1000) bad("rk4_substeps", "must be in [1, 1000]");
  if (max_sqp_iterations < 1 || max_sqp_iterations > 1000) bad("solver.max_sqp_iterations", "must be in [1, 1000]");
  if (!std::isfinite(tolerance) || tolerance <= 0) bad("solver.tolerance", "must be finite and > 0");
  if (!std::isfinite(max_solve_time_s) || max_solve_time_s < 0) bad("max_solve_time_s", "must be finite and >= 0");
  if (!(qp_warm_start_shift >= 0 && qp_warm_start_shift <= 1)) bad("qp_warm_start_shift", "must be in [0, 1]");
  if (!(armijo > 0 && armijo < 0.5)) bad("armijo", "must be in (0, 0.5)");
  if (!(backtrack > 0 && backtrack < 1)) bad("backtrack", "must be in (0, 1)");
  if (!(step_min > 0 && step_min <= 1)) bad("step_min", "must be in (0, 1]");
  if (!(max_servo_step > 0) || !std::isfinite(max_servo_step)) bad("max_servo_step", "must be finite and > 0");
  if (prediction_backlash) {
    if (!prediction_backlash_half_width_rad.allFinite() || (prediction_backlash_half_width_rad.array() < 0).any())
      bad("prediction_backlash_half_width_rad", "must be finite and >= 0");
    if (!(prediction_backlash_smoothing > 0 && prediction_backlash_smoothing <= 1))
      bad("prediction_backlash_smoothing", "must be in (0, 1]");
    if (qp_formulation != NmpcQpFormulation::condensed)
      bad("solver.qp_formulation",
          "the backlash in the NMPC prediction (nmpc_prediction_includes: gimbal_backlash) needs \"condensed\"");
  }
  qp.validate();
}

void NmpcSettings::validate(const VehicleParams& vehicle) const {
  validate();
  const ModelConstants c = make_model_constants(vehicle, prediction_gravity_m_s2, false);
  const double h = sample_time_s / rk4_substeps;
  const double wn = c.servo_omega_n_rad_s.maxCoeff();
  if (h * wn > max_servo_step)
    bad("rk4_substeps", "too coarse for the servo: h * omega_n = " + std::to_string(h * wn) + " > " +
                            std::to_string(max_servo_step) + " (h = Ts / substeps, omega_n = " +
                            std::to_string(wn) + " rad/s); use at least " +
                            std::to_string(static_cast<int>(std::ceil(sample_time_s * wn / max_servo_step))) +
                            " substeps");
}

NmpcSettings nmpc_settings(const NmpcConfig& c) {
  NmpcSettings s;
  s.sample_time_s = c.sample_time_s;
  s.horizon = c.prediction_horizon;
  s.control_horizon_blocks = c.control_horizon_blocks;
  s.weights = c.weights;
  s.omega_abs_max_rad_s = c.omega_abs_max_rad_s;
  s.position_down_max_m = c.position_down_max_m;
  s.velocity_horizontal_abs_max_m_s = c.velocity_horizontal_abs_max_m_s;
  s.gimbal_abs_max_rad = c.gimbal_abs_max_rad;
  s.throttle_min = c.throttle_min;
  s.throttle_max = c.throttle_max;
  s.gimbal_rate_abs_max_rad_s = c.gimbal_rate_abs_max_rad_s;
  s.prediction_gravity_m_s2 = c.prediction_gravity_m_s2;
  s.rk4_substeps = c.rk4_substeps;
  if (c.solver_method == "sqp") {
    s.method = NmpcMethod::sqp;
  } else if (c.solver_method == "rti") {
    s.method = NmpcMethod::rti;
  } else {
    bad("solver.method", "must be \"sqp\" or \"rti\"");
  }
  if (c.qp_formulation == "condensed") {
    s.qp_formulation = NmpcQpFormulation::condensed;
  } else if (c.qp_formulation == "sparse") {
    s.qp_formulation = NmpcQpFormulation::sparse;
  } else {
    bad("solver.qp_formulation", "must be \"condensed\" or \"sparse\"");
  }
  s.max_sqp_iterations = c.max_sqp_iterations;
  s.tolerance = c.tolerance;
  s.warm_start = c.warm_start;
  return s;
}

}  // namespace vtvl
