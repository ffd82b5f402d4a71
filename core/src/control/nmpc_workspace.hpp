// The NMPC's opaque workspace (Nmpc::Impl): model, QP layout and solver,
// the SQP iterate, the warm-start plan and every work vector, all sized in setup.
#pragma once
#include <chrono>
#include <memory>
#include <vector>

#include "control/nmpc_condensed.hpp"
#include "control/nmpc_ocp.hpp"
#include "control/nmpc_prediction.hpp"
#include "vtvl/model.hpp"
#include "vtvl/nmpc.hpp"
#include "vtvl/qp.hpp"

namespace vtvl {

struct Nmpc::Impl {
  using Clock = std::chrono::steady_clock;

  NmpcSettings s;                         // validated settings
  NmpcDims dims;                          // sizes
  NmpcInfo info;                          // last step's statistics
  NmpcSolution sol;                       // last step's plan
  std::unique_ptr<VehicleModel> model;    // prediction model (no drag)
  nmpc::Prediction pred;                  // RK4 over one sample at the current mass
  nmpc::OcpLayout lay;                    // sparse QP layout, P, A (the NLP's KKT residual and merit work on it)
  nmpc::CondensedQp cond;                 // condensed QP (qp_formulation == condensed)
  QpSolver qp;                            // interior-point solver of the QP as posed (condensed or sparse)
  Reference reference;                    // scenario reference (if given)
  bool has_reference = false;             // step(t, ...) available
  bool ready = false;                     // setup() done

  Vec4 umin, umax;                        // input box [rad, rad, rad, -]
  Vec3 rate_step;                         // gimbal_rate_abs_max * Ts [rad]
  Eigen::Matrix<double, kNy, 1> qy;       // output weights
  Vec4 ru, rdu;                           // input and input-increment weights
  double default_mass_kg = 0;             // at the vehicle's initial fuel [kg]

  // Per-step data.
  double mass_kg = 0;                     // mass the model is set to [kg]
  Vec4 uref;                              // [0, 0, 0, hover throttle]
  State xhat;                             // state estimate x_0
  Vec4 uprev;                             // previous command clipped to the box
  MatX R;                                 // references r_1..r_N, ny x N

  // SQP iterate and its linearisation.
  MatX X, U;                              // x_0..x_N (nx x N+1), U_b (nu x nb)
  double eps = 0;                         // slack
  VecX y;                                 // multipliers of the QP rows (OSQP sign convention)
  MatX D;                                 // shooting defects F(x_k, u_k) - x_{k+1}, nx x N
  std::vector<nmpc::Sens> S;              // sensitivities [dF/dx dF/du] of the N intervals
  VecX dz, ys;                            // QP step and multipliers in the sparse layout (condensed: expanded)
  VecX qp_x0;                             // zero primal guess of the QP warm start (size of the QP as posed)
  bool qp_warm = false;                   // y holds multipliers to warm-start the next QP from
  VecX q, l, u;                           // QP gradient and bounds at the iterate (delta form)
  VecX grad;                              // work: q + A'y
  VecX Adz;                               // A dz
  MatX Xt, Ut;                            // line-search trial
  double epst = 0;                        // trial slack
  double merit_mu = 0;                    // l1 penalty parameter

  // Backlash in the prediction (prediction_backlash, II-naive): the servo sees
  // the play v_b = g(v_{b-1}, U_b), v_{-1} = p0 (nmpc_play.hpp).
  bool play_on = false;                   // settings.prediction_backlash
  Vec3 play_hw = Vec3::Zero();            // half-widths [rad]
  Vec3 play_eps = Vec3::Zero();           // softplus widths [rad]
  Vec3 p0 = Vec3::Zero();                 // current play position (set_play) [rad]
  MatX V, Vt;                             // inputs the model sees per block (iterate, trial), nu x nb
  MatX Vd;                                // dv_b/dU_j per gimbal axis, 3 x nb^2, column b nb + j (j <= b)
  std::vector<nmpc::PlayB> Bg;            // dF/dv of the gimbal axes per stage (before the chain rule)

  // Warm start: the last plan, shifted at the start of each step.
  bool plan_valid = false;                // a plan exists
  MatX Xplan, Uplan;                      // nx x N+1, nu x N (per step)
  double eps_plan = 0;                    // its slack
  VecX yplan;                             // its multipliers
  bool prepared = false;                  // RTI: prepare() done for the next feedback
  bool shifted = false;                   // the plan was shifted for the coming step
  double prep_time_s = 0;                 // wall time of the last preparation [s]
  Clock::time_point t_start;              // start of the current step

  void setup(const VehicleParams& vehicle, const NmpcSettings& settings, const Reference* ref);

  // nmpc_linearise.cpp
  void set_mass(double m);
  void set_reference(double t_s);
  void effective_inputs(const MatX& Uc, MatX& Vc, bool derivatives);  // Vc (and Vd) from Uc
  void shift_plan();
  void initial_guess(bool use_plan);
  void linearise();                       // D, sensitivities into A, shooting-row bounds
  void build_vectors();                   // q and the bounds of the linear rows
  double cost(const MatX& Xc, const MatX& Uc, double e) const;
  void kkt_residual(const VecX& mult, double& stat, double& primal, double& comp);
  void multiply_A(const VecX& v, VecX& out) const;
  bool condensed() const { return s.qp_formulation == NmpcQpFormulation::condensed; }

  // nmpc_solver.cpp
  NmpcStatus solve_sqp();
  NmpcStatus solve_rti();
  QpStatus solve_qp();                    // the QP at the iterate (q, l, u built): step into dz, ys
  double line_search(const VecX& dz, const VecX& ymult);
  void trial_point(const VecX& dz, double alpha);  // Xt, Ut, epst = iterate + alpha dz
  bool check_inputs(const State& x0, const Input& u_prev, double m) const;
  void prepare(double t_s, double m, const State* x0);  // shift, mass, reference, linearise
  NmpcStatus run(const State& x0, const Input& u_prev, double m, Input& u_out);
  void finish(NmpcStatus st, Input& u_out, const Input& u_prev, double m);
  double seconds_since_start() const;
};

}  // namespace vtvl
