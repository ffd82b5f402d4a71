// The NMPC of paper section 3 (Table 1): a multiple-shooting optimal control
// problem solved by SQP with a Gauss-Newton Hessian, each QP by the sparse
// interior-point QpSolver (SuiteSparse LDL' of its KKT system), posed either
// condensed (default) or on the uncondensed (sparse) structure.
//
// Optimal control problem (Ts = sample_time_s, N = horizon):
//
//   min   sum_{k=1..N} (y_k - r_k)' Qy (y_k - r_k)
//       + sum_{k=0..N-1} (u_k - u_ref)' Ru (u_k - u_ref) + du_k' Rdu du_k
//       + slack_weight * eps^2
//   over  x_0..x_N (21-state of eq. 1), u_0..u_{N-1} (blocked), eps
//   s.t.  x_0 = x_hat                                   (the estimate)
//         x_{k+1} = F(x_k, u_k)                         k = 0..N-1
//         u_min <= u_k <= u_max                         (gimbal +-gimbal_abs_max_rad,
//                                                        throttle in [throttle_min, throttle_max])
//         |u_k,gimbal - u_{k-1},gimbal| / Ts <= gimbal_rate_abs_max_rad_s   (u_{-1} = u_prev, hard)
//         lo - eps <= y_k <= hi + eps                   k = 1..N (soft, one scalar eps):
//             |omega| <= omega_abs_max_rad_s, p_down <= position_down_max_m,
//             |v_n|, |v_e| <= velocity_horizontal_abs_max_m_s
//         eps >= 0
//
//   y = [omega, p, v] (VehicleModel::output); du_0 = u_0 - u_prev,
//   du_k = u_k - u_{k-1}; u_ref = [0, 0, 0, hover throttle ratio at the
//   current mass]; Qy, Ru, Rdu diagonal from the controller file (Table 1).
//
// Prediction model F: RK4 with rk4_substeps equal substeps over Ts of
// VehicleModel(vehicle, prediction_gravity_m_s2, drag = false): flat Earth,
// rigid body (eqs. 13-16) + gimbal servo (eq. 10) + throttle (eqs. 4-5); no
// backlash, compliance, motor lag, command filter, drag or wind. Mass, CG and
// inertia are those of the mass given to the step (mass_properties(
// fuel_for_mass(mass))), held over the horizon. The sensitivities dF/dx,
// dF/du are the exact derivatives of the RK4 map, chained through the stages
// from the model's stage Jacobians: written out by hand in their block
// structure (checked against the AD Jacobians of VehicleModel::jacobians),
// only nonzero blocks multiplied, the constant p/v columns not propagated.
//
// Move blocking: control_horizon_blocks [n_0, n_1, ...] (sum <= N) makes
// u_k constant on each block; the last block extends to step N - 1. [4, 2]:
// u_0..u_3 = U_0, u_4..u_7 = U_1. [1, 1, ..., 1] (N ones) is no blocking.
//
// References: r_k = [0, p_r(t + k Ts), v_r(t + k Ts)] for k = 1..N from the
// scenario's Reference (preview). Body-rate references are zero; the velocity
// reference is the reference's own velocity d p_r/dt (default, consistent with
// the position ramp) or zero (VelocityReference::zero).
//
// Attitude parametrisation: the states are the full 21-state including
// the 4 quaternion components. The quaternion norm is fixed by the shooting
// equalities (x_0 given), so the QP stays well posed; RK4 lets the norm drift
// by O(h^4) over the 0.8 s horizon, which is tolerated (no renormalisation in
// the prediction, so F stays smooth and its sensitivities exact).
//
// QP formulation (qp_formulation): `sparse` is the multiple-shooting QP over
// x_0..x_N, the blocked inputs and eps, in delta form around the iterate
// (rows: initial value, shooting, input box, gimbal rate, soft outputs, eps >= 0).
// `condensed` (default) eliminates the states with the linearised shooting
// equations, dx_0 = x_hat - x_0, dx_{k+1} = A_k dx_k + B_k dU_b(k) + d_k, so
// the QP has only the blocked input steps and d eps (2 x 4 + 1 = 9 variables,
// 103 rows for Table 1) with a dense reduced Hessian; its rows are the sparse
// QP's rows from the input box on, the shooting multipliers come back by the
// backward recursion of the sparse QP's stationarity in dx_k, and the
// expanded step and multipliers solve the sparse QP, so the merit function and
// the NLP KKT residual below are computed identically for both. Each QP is
// warm-started (QpSolver::solve_warm) from the iterate's multipliers when it
// has them (the shifted plan, the last SQP iteration), falling back to the
// fresh Mehrotra start if that does not converge (qp_warm_start_shift).
//
// Solver: SQP with Gauss-Newton Hessian (constant, since y and u enter the
// cost linearly), l1 merit line search (Armijo backtracking), warm start by
// shifting the last plan, termination on the NLP KKT residual (infinity norm
// of stationarity, constraint violation and complementarity). RTI mode: one QP
// per step with a full step, split into prepare() (shift + linearise at the
// predicted trajectory; condensed: also G_k, the reduced Hessian and the
// constraint matrix) and feedback() (embed x_hat and u_prev, solve one QP).
// A failed step never returns garbage: the command is then the shifted previous
// plan, else hover trim, clipped to the bounds, and the status says so.
//
// II-naive variant (prediction_backlash, scenario cases with
// "nmpc_prediction_includes": ["gimbal_backlash"]): the servo of the
// prediction model sees the gimbal side v of a play instead of the command u.
// Per block b (move blocking), v_b = g(v_{b-1}, U_b), v_{-1} = p_0 (the
// play estimate given by set_play), per gimbal axis with half-width hw:
//   g(p, u) = p + sp(u - hw - p) - sp(p - u - hw),  sp(z) = eps ln(1 + e^{z/eps}),
// a smooth clamp of p into [u - hw, u + hw] (error <= eps ln 2 against the
// exact clamp), eps = prediction_backlash_smoothing * hw; throttle unaffected,
// hw = 0 gives v = u exactly. The servo motor is taken as fast (its 20 ms lag
// against the 100 ms sample). The shooting equations become
// x_{k+1} = F(x_k, v_{b(k)}), with the cost, the input box and the rate bounds
// still on the commands U. The shooting rows of the sparse layout (NLP KKT
// residual, merit) then carry dF/dv dv_b/dU_j for all blocks j <= b(k)
// (dv_b/dU_j diagonal per axis, lower block-triangular); the condensed
// recursion is G_{k+1} = A_k G_k + B_k dv_{b(k)}/dU. Only the condensed QP
// formulation supports it (setup refuses `sparse`). Inside the play dv/du is
// ~0 (e^{-hw/eps}): near the exact clamp (small eps) the gimbal commands lose
// their gradient there, which is what makes the paper's II-naive unstable in
// ours too (README); a wider eps leaks it back.
//
// Lifecycle: setup() allocates; step(), prepare() and feedback() allocate nothing.
#pragma once
#include <memory>
#include <vector>

#include "vtvl/controller.hpp"
#include "vtvl/qp.hpp"
#include "vtvl/scenario.hpp"
#include "vtvl/types.hpp"
#include "vtvl/vehicle.hpp"

namespace vtvl {

enum class NmpcMethod {
  sqp,  // SQP iterations to convergence (or to the iteration / time cap)
  rti,  // real-time iteration: one QP per step, preparation split from feedback
};
const char* to_string(NmpcMethod m);

// How each SQP iteration's QP is posed to the QpSolver (same solution either way).
enum class NmpcQpFormulation {
  condensed,  // states eliminated through the linearised shooting equations: blocked inputs + slack only
  sparse,     // the multiple-shooting QP over all states, blocked inputs and the slack
};
const char* to_string(NmpcQpFormulation f);

enum class NmpcVelocityReference {
  reference,  // v_r = d p_r / dt of the scenario reference
  zero,       // v_r = 0
};

// Settings of the NMPC; defaults are the paper's (Table 1). Call validate() (setup does).
struct NmpcSettings {
  double sample_time_s = 0.1;                       // Ts [s]
  int horizon = 8;                                  // N, prediction horizon [samples]
  std::vector<int> control_horizon_blocks{4, 2};    // move-blocking block lengths [samples]
  NmpcWeights weights;                              // Qy, Ru, Rdu, slack weight (SI, angles in rad)
  Vec3 omega_abs_max_rad_s{deg2rad(2), deg2rad(15), deg2rad(15)};  // soft |omega| bound [rad/s]
  double position_down_max_m = 0.0;                 // soft p_down <= this [m]
  Vec2 velocity_horizontal_abs_max_m_s{2, 2};       // soft |v_n|, |v_e| bound [m/s]
  Vec3 gimbal_abs_max_rad{deg2rad(3), deg2rad(15), deg2rad(15)};  // hard gimbal command bound [rad]
  double throttle_min = 0.5;                        // hard throttle ratio lower bound [-]
  double throttle_max = 1.0;                        // hard throttle ratio upper bound [-]
  Vec3 gimbal_rate_abs_max_rad_s{deg2rad(30), deg2rad(100), deg2rad(100)};  // hard |du|/Ts bound [rad/s]
  double prediction_gravity_m_s2 = kStandardGravity;  // flat-Earth gravity of the prediction model [m/s^2]
  int rk4_substeps = 4;                             // RK4 substeps per sample [-]
  NmpcMethod method = NmpcMethod::sqp;              // full SQP or RTI
  NmpcQpFormulation qp_formulation = NmpcQpFormulation::condensed;  // QP posed condensed or sparse
  // QP warm start (QpSolver::solve_warm) from the multipliers of the iterate
  // (shifted plan, or the last SQP iteration) with slacks and multipliers
  // kept this far inside; 0 = every QP from Mehrotra's fresh start. A warm
  // start that fails falls back to the fresh one.
  double qp_warm_start_shift = 1e-4;
  int max_sqp_iterations = 10;                      // SQP iteration cap per step [-]
  double tolerance = 1e-6;                          // KKT residual for convergence (inf-norm)
  bool warm_start = true;                           // shift the last plan (else cold start from hover trim)
  double max_solve_time_s = 0.05;                   // wall-time cap per step, checked between iterations; 0 = none [s]
  NmpcVelocityReference velocity_reference = NmpcVelocityReference::reference;  // v_r choice
  double armijo = 1e-4;                             // sufficient-decrease constant of the line search [-]
  double backtrack = 0.5;                           // step reduction factor of the line search [-]
  double step_min = 1e-3;                           // smallest line-search step [-]
  double max_servo_step = 1.6;                      // largest h * omega_n of the RK4 substep [-]
  QpSettings qp = default_qp_settings();            // settings of each QP
  // II-naive: the gimbal backlash in the prediction model (a smooth play on
  // the servo reference, see the header comment). Condensed QP only.
  bool prediction_backlash = false;                 // play in the prediction on/off
  Vec3 prediction_backlash_half_width_rad = Vec3::Zero();  // hw per gimbal axis [rad] (0: no play on that axis)
  double prediction_backlash_smoothing = 0.05;      // softplus width eps as a fraction of hw [-]

  static QpSettings default_qp_settings();          // tight tolerance for a 1e-6 NLP KKT residual
  void validate() const;                            // throws vtvl::InputError naming the bad field
  // Also checks the RK4 substep against the vehicle's servo: h * omega_n <= max_servo_step.
  void validate(const VehicleParams& vehicle) const;
};

// The NMPC section of a controller file as settings.
NmpcSettings nmpc_settings(const NmpcConfig& config);

// Sizes of the OCP and of its QP.
struct NmpcDims {
  int nx = kNx;             // states per stage
  int nu = kNu;             // inputs per stage
  int ny = kNy;             // tracked outputs per stage
  int horizon = 0;          // N
  int blocks = 0;           // free input moves (move-blocking blocks)
  // Of the QP given to the QpSolver (qp_formulation):
  int num_variables = 0;    // sparse: (N+1) nx + blocks nu + 1 slack; condensed: blocks nu + 1
  int num_constraints = 0;  // sparse: initial value, shooting, input, rate, soft-output, slack rows;
                            // condensed: input, rate, soft-output, slack rows
  int a_nonzeros = 0;       // structural nonzeros of the constraint matrix
  int p_nonzeros = 0;       // nonzeros of the upper triangle of the Hessian
};

enum class NmpcStatus {
  solved,          // SQP converged: KKT residual <= tolerance
  max_iterations,  // SQP iteration cap reached; the last (QP-feasible) iterate is applied
  time_limit,      // wall-time cap reached; the last (QP-feasible) iterate is applied
  rti_step,        // RTI: one QP solved and its full step applied
  qp_failed,       // the first QP failed: fallback command applied
  invalid_input,   // non-finite x0, u_prev, mass or reference: fallback command applied
  not_setup,       // step() before setup(): hover trim not available, zero gimbal, throttle_min
};
const char* to_string(NmpcStatus s);
// True for statuses whose command is an optimised one (solved, max_iterations, time_limit, rti_step).
bool is_optimized(NmpcStatus s);

enum class NmpcCommandSource {
  optimized,     // u_0 of this step's solution
  shifted_plan,  // fallback: the previous plan shifted by one sample
  hover_trim,    // fallback: zero gimbal, hover throttle at the current mass
};
const char* to_string(NmpcCommandSource s);

// Statistics of the last step.
struct NmpcInfo {
  NmpcStatus status = NmpcStatus::not_setup;               // outcome
  NmpcCommandSource command_source = NmpcCommandSource::hover_trim;  // where the command came from
  QpStatus last_qp_status = QpStatus::invalid_input;       // status of the last QP solved
  int sqp_iterations = 0;                                  // QPs solved (SQP iterations) this step
  int qp_iterations = 0;                                   // interior-point iterations, summed
  int qp_warm_fallbacks = 0;                               // warm-started QPs that fell back to the fresh start
  double kkt_residual = 0;                                 // NLP KKT residual at the returned iterate (inf-norm)
  double stationarity = 0;                                 // ||grad L||_inf at the returned iterate
  double constraint_violation = 0;                         // max violation of equalities and bounds
  double cost = 0;                                         // OCP objective at the returned iterate
  double slack = 0;                                        // eps of the soft output bounds
  double step_length = 0;                                  // last line-search step alpha [-]
  double solve_time_s = 0;                                 // wall time of the step [s]
  double preparation_time_s = 0;                           // of which shift + linearisation (RTI split) [s]
  double feedback_time_s = 0;                              // of which QP and update after x_hat arrived [s]
};

// The plan of the last step (the iterate the command came from).
struct NmpcSolution {
  MatX x;           // predicted states x_0..x_N, nx x (N+1)
  MatX u;           // inputs u_0..u_{N-1} (blocked), nu x N
  MatX y;           // outputs y_0..y_N, ny x (N+1)
  MatX reference;   // output references r_1..r_N, ny x N
  double slack = 0; // eps
};

class Nmpc {
 public:
  Nmpc();
  ~Nmpc();
  Nmpc(const Nmpc&) = delete;
  Nmpc& operator=(const Nmpc&) = delete;

  // Builds the model, the QP pattern and the workspace. `reference` (copied)
  // serves step(t, ...); without it only step_with_reference() works.
  // Throws vtvl::InputError on bad settings.
  void setup(const VehicleParams& vehicle, const NmpcSettings& settings, const Reference* reference = nullptr);

  // One control step at time t_s: references from the scenario preview
  // p_r(t + k Ts). Writes a finite, bounded command to u_out and returns the status.
  NmpcStatus step(double t_s, const State& x0, const Input& u_prev, double mass_kg, Input& u_out);
  // Same with explicit output references r_1..r_N (ny x N, column k-1 = r_k).
  NmpcStatus step_with_reference(const State& x0, const Input& u_prev, double mass_kg,
                                 const Eigen::Ref<const MatX>& reference, Input& u_out);

  // RTI split. prepare(): shift the last plan and linearise at the predicted
  // trajectory for the step at t_s (call right after sending a command);
  // feedback(): embed the new estimate and u_prev, solve one QP, write u_out.
  // In RTI mode step() = prepare() (if not already done) + feedback().
  void prepare(double t_s, double mass_kg);
  NmpcStatus feedback(const State& x0, const Input& u_prev, Input& u_out);

  void reset();  // forget the warm start (next step starts cold)
  // Constant disturbances the prediction model carries from now on (an
  // observer's estimate: offset-free MPC). Zero after setup.
  void set_disturbance(const Vec3& force_ned_N, const Vec3& moment_body_Nm);
  // The current gimbal-side play position p_0 per axis (prediction_backlash;
  // the EKF's play estimate). Zero after setup; ignored without the backlash.
  void set_play(const Vec3& play_rad);
  // Replaces the reference step(t, ...) previews (a replanned flight plan).
  void set_reference(const Reference& reference);

  const NmpcDims& dims() const;
  const NmpcSettings& settings() const;
  const NmpcSolution& solution() const;
  const NmpcInfo& info() const;
  bool is_setup() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace vtvl
