// Sparse convex QP solver of the NMPC: a Mehrotra predictor-corrector
// primal-dual interior-point method on a regularised quasi-definite KKT system.
//
//   minimize 0.5 x'Px + q'x   subject to   l <= Ax <= u
//
// P (n x n) symmetric positive semidefinite, given as its upper triangle or in
// full (strictly lower entries are ignored); A (m x n). Bounds with magnitude
// >= QpSettings::infinity are infinite; l_i == u_i is an equality row.
// Multipliers follow OSQP: y = y_upper - y_lower, so Px + q + A'y = 0.
//
// Lifecycle: setup() allocates everything (Ruiz scaling, AMD ordering,
// symbolic LDL'); update_values(), solve() and solve_warm() allocate nothing.
#pragma once
#include <Eigen/SparseCore>
#include <memory>

#include "vtvl/types.hpp"

namespace vtvl {

// Outcome of QpSolver::solve().
enum class QpStatus {
  solved,             // residuals and duality gap within tolerance
  max_iter,           // iteration limit reached before convergence
  primal_infeasible,  // a certificate y with A'y = 0, u'y+ - l'y- < 0 was found
  dual_infeasible,    // a certificate d with Pd = 0, q'd < 0, Ad in the recession cone was found
  numerical_error,    // factorisation failed or non-finite values appeared
  invalid_input,      // setup/update rejected the data, or solve() before setup()
};
const char* to_string(QpStatus s);

// Linear-algebra backend of the KKT system.
enum class KktBackend {
  sparse_ldl,  // SuiteSparse AMD + LDL (production)
  dense,       // Eigen dense LU of the same matrix (test oracle, small problems only)
};
const char* to_string(KktBackend b);

// Solver settings; defaults are the NMPC's. Call validate() (setup does).
struct QpSettings {
  double eps_abs = 1e-6;         // absolute tolerance on primal/dual residual and duality gap (inf-norms, unscaled)
  double eps_rel = 0.0;          // relative tolerance (scaled by the size of the terms of each residual)
  int max_iter = 200;            // maximum number of interior-point iterations
  double eps_primal_inf = 1e-8;  // relative tolerance of a primal infeasibility certificate
  double eps_dual_inf = 1e-8;    // relative tolerance of a dual infeasibility certificate
  double reg_primal = 1e-9;      // static regularisation rho added to the (1,1) block of the factor
  double reg_dual = 1e-9;        // static regularisation delta subtracted on equality/free rows of the factor
  double reg_max = 1e-2;         // largest regularisation tried when the factorisation breaks down
  int refine_steps = 4;          // iterative-refinement steps against the unregularised KKT matrix
  double refine_tol = 1e-13;     // stop refining when the relative KKT residual is below this
  int scaling_iter = 15;         // Ruiz equilibration passes (0 disables scaling)
  double step_fraction = 0.995;  // fraction of the step to the boundary of the positive orthant [-]
  double infinity = 1e19;        // bound magnitudes at or above this are infinite
  KktBackend kkt_backend = KktBackend::sparse_ldl;  // linear-algebra backend
  bool verbose = false;          // print one line per iteration to stdout

  void validate() const;  // throws vtvl::InputError naming the bad field
};

// Statistics of the last solve; residuals are unscaled, absolute, infinity norms.
struct QpInfo {
  QpStatus status = QpStatus::invalid_input;  // outcome
  int iterations = 0;                         // interior-point iterations taken
  double primal_residual = 0.0;               // max violation of l <= Ax <= u
  double dual_residual = 0.0;                 // ||Px + q + A'y||_inf
  double duality_gap = 0.0;                   // |x'Px + q'x + u'y+ - l'y-|
  double objective = 0.0;                     // 0.5 x'Px + q'x
  double mu = 0.0;                            // final mean complementarity (scaled problem)
  bool warm_started = false;                  // solved from the solve_warm guess (no fresh-start fallback)
  int kkt_failed_pivot = -1;                  // KKT row whose pivot was zero/non-finite at the last factorisation (-1: none)
};

// Primal-dual solution of the last solve (unscaled).
struct QpSolution {
  VecX x;  // primal solution, size n
  VecX y;  // constraint multipliers y = y_upper - y_lower, size m
};

// Non-owning view of a compressed-sparse-column matrix (0-based, sorted rows).
struct CscView {
  int rows = 0;                    // number of rows
  int cols = 0;                    // number of columns
  const int* col_ptr = nullptr;    // column pointers, size cols + 1
  const int* row_ind = nullptr;    // row indices, size col_ptr[cols]
  const double* values = nullptr;  // numeric values, size col_ptr[cols]
};
using SparseMat = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;
CscView csc_view(const SparseMat& M);  // view of a compressed Eigen matrix

// The interior-point solver. Not copyable; one instance per problem structure.
class QpSolver {
 public:
  QpSolver();
  ~QpSolver();
  QpSolver(const QpSolver&) = delete;
  QpSolver& operator=(const QpSolver&) = delete;

  // Stores the pattern and values, scales, orders and analyses the KKT
  // matrix. Throws vtvl::InputError on inconsistent sizes or bad settings.
  void setup(const CscView& P, const double* q, const CscView& A, const double* l, const double* u,
             const QpSettings& settings = {});
  void setup(const SparseMat& P, const VecX& q, const SparseMat& A, const VecX& l, const VecX& u,
             const QpSettings& settings = {});

  // New values with the sparsity pattern given to setup() (nnz-aligned arrays);
  // a null pointer keeps that item. Allocates nothing. Returns false (and
  // sets status invalid_input) if the data are inconsistent.
  bool update_values(const double* P_values, const double* q, const double* A_values, const double* l,
                     const double* u);
  bool update_values(const SparseMat& P, const VecX& q, const SparseMat& A, const VecX& l, const VecX& u);

  // Runs the interior-point method from a fresh starting point. Allocates nothing.
  QpStatus solve();
  // Runs it from a guess x (size n) and y (size m, OSQP signs): slacks from
  // Ax, multipliers from y, each at least theta inside the positive orthant
  // (of the scaled problem). If that start has not reached `solved` within
  // max(10, max_iter / 4) iterations, solves again from the fresh start
  // (the iterations of both count). Allocates nothing.
  QpStatus solve_warm(const double* x, const double* y, double theta);

  const QpSolution& solution() const;
  const QpInfo& info() const;
  const QpSettings& settings() const;
  int num_variables() const;
  int num_constraints() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace vtvl
