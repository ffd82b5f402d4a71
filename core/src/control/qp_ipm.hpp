// The Mehrotra predictor-corrector interior-point method of the QP solver,
// working on the scaled problem held by QpData.
//
// Each finite side of an inequality row gets a slack and a multiplier:
//   a_i'x - s_l = l_i,  s_l, z_l >= 0      a_i'x + s_u = u_i,  s_u, z_u >= 0
// with y_i = z_u - z_l; equality rows keep a free y_i; free rows y_i = 0.
// Eliminating (s, z) leaves the quasi-definite system
//   [P + rho I, A'; A, -(W + delta I)] [dx; dy] = rhs,  W_i = 1/(z_l/s_l + z_u/s_u)
// factorised once per iteration and solved twice (predictor, corrector) with
// iterative refinement against the unregularised matrix.
#pragma once
#include <vector>

#include "control/qp_data.hpp"
#include "control/qp_kkt.hpp"

namespace vtvl::qp {

class Ipm {
 public:
  // Allocates the workspace for the sizes of d; keeps the pointers.
  void setup(const QpData* d, KktMatrix* K, KktFactorisation* backend, const QpSettings* settings);
  // Solves from a fresh starting point, or warm from the unscaled guess
  // (x0, y0) pushed theta into the interior, and writes the unscaled
  // solution. max_iter > 0 overrides the settings' iteration cap.
  QpStatus run(QpInfo& info, QpSolution& sol, const double* x0 = nullptr, const double* y0 = nullptr,
               double theta = 0.0, int max_iter = 0);

 private:
  void initial_point();
  void warm_point(const double* x0, const double* y0, double theta);
  void residuals();
  bool converged(QpInfo& info);
  void fill_kkt_constant();
  void fill_kkt(bool initial);
  bool factor(bool initial);
  void solve_refined();
  void direction(bool corrector, double sigma_mu);
  double max_step() const;
  bool primal_certificate();
  bool dual_certificate();
  void unscale(QpSolution& sol) const;

  const QpData* d_ = nullptr;
  KktMatrix* K_ = nullptr;
  KktFactorisation* kkt_ = nullptr;
  KktFactorStatus last_factor_;  // of the last factorisation (its failing pivot, if any)
  const QpSettings* set_ = nullptr;
  int n_ = 0;                 // variables
  int m_ = 0;                 // rows
  int n_pairs_ = 0;           // complementarity pairs (finite inequality sides)
  double mu_ = 0.0;           // mean complementarity
  double rho_ = 0.0;          // current primal regularisation of the factor
  double delta_ = 0.0;        // current dual regularisation of the factor

  std::vector<double> x_, y_, sl_, su_, zl_, zu_;           // iterate (scaled)
  std::vector<double> dx_, dy_, dsl_, dsu_, dzl_, dzu_;     // search direction
  std::vector<double> asl_, asu_, azl_, azu_;               // affine (predictor) direction of s, z
  std::vector<double> rd_;                                  // dual residual Px + q + A'y
  std::vector<double> rpl_, rpu_;                           // primal residuals Ax - s_l - l, Ax + s_u - u (eq: Ax - l)
  std::vector<double> px_, ax_, aty_, adx_, winv_;          // products and 1/W
  std::vector<double> rhs_, sol_, res_, best_, tmp_, reg_;  // KKT right-hand side, solution, refinement work
  std::vector<double> cert_n_, cert_m_;                     // infeasibility certificate work
  std::vector<double> pdiag_;                               // diagonal of the (1,1) block of K without rho
};

}  // namespace vtvl::qp
