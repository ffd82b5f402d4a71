// QpSolver: lifecycle (setup / update_values / solve) over QpData, the KKT
// matrix and its backend, and the interior-point method.
#include <string>

#include "control/qp_data.hpp"
#include "control/qp_ipm.hpp"
#include "control/qp_kkt.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/qp.hpp"

namespace vtvl {

struct QpSolver::Impl {
  QpSettings settings;                      // settings given to setup()
  qp::QpData data;                          // pattern, raw and scaled values
  qp::KktMatrix kkt;                        // KKT pattern and values
  std::unique_ptr<qp::KktFactorisation> backend;  // factorisation
  qp::Ipm ipm;                              // interior-point method workspace
  QpSolution solution;                      // last solution (unscaled)
  QpInfo info;                              // last statistics
  bool ready = false;                       // setup() succeeded and the data are valid
};

QpSolver::QpSolver() : impl_(std::make_unique<Impl>()) {}
QpSolver::~QpSolver() = default;

void QpSolver::setup(const CscView& P, const double* q, const CscView& A, const double* l, const double* u,
                     const QpSettings& settings) {
  settings.validate();
  Impl& s = *impl_;
  s.ready = false;
  s.settings = settings;
  s.data.setup(P, A, settings.infinity);
  if (!q || (s.data.m > 0 && (!l || !u))) throw InputError("", "qp", "q, l and u must be given");
  if (!s.data.set_values(P.values, q, A.values, l, u))
    throw InputError("", "qp", "non-finite matrix/cost value or l > u");
  s.data.scale(settings.scaling_iter);
  s.kkt.setup(s.data);
  s.backend = settings.kkt_backend == KktBackend::dense ? qp::make_dense_factorisation() : qp::make_sparse_ldl_factorisation();
  s.backend->setup(s.kkt);
  s.ipm.setup(&s.data, &s.kkt, s.backend.get(), &s.settings);
  s.solution.x.setZero(s.data.n);
  s.solution.y.setZero(s.data.m);
  s.info = QpInfo{};
  s.ready = true;
}

void QpSolver::setup(const SparseMat& P, const VecX& q, const SparseMat& A, const VecX& l, const VecX& u,
                     const QpSettings& settings) {
  if (!P.isCompressed() || !A.isCompressed()) throw InputError("", "qp", "P and A must be compressed");
  if (q.size() != P.cols() || l.size() != A.rows() || u.size() != A.rows())
    throw InputError("", "qp", "q, l, u sizes do not match P and A");
  setup(csc_view(P), q.data(), csc_view(A), l.data(), u.data(), settings);
}

bool QpSolver::update_values(const double* P_values, const double* q, const double* A_values, const double* l,
                             const double* u) {
  Impl& s = *impl_;
  if (s.backend == nullptr) return false;
  s.ready = s.data.set_values(P_values, q, A_values, l, u);
  if (!s.ready) {
    s.info = QpInfo{};
    s.info.status = QpStatus::invalid_input;
    return false;
  }
  s.data.scale(s.settings.scaling_iter);
  return true;
}

bool QpSolver::update_values(const SparseMat& P, const VecX& q, const SparseMat& A, const VecX& l, const VecX& u) {
  const Impl& s = *impl_;
  if (s.backend == nullptr) return false;
  const bool sizes_ok = P.isCompressed() && A.isCompressed() && P.cols() == s.data.n && A.rows() == s.data.m &&
                        P.nonZeros() == static_cast<long>(s.data.p_src.size()) &&
                        A.nonZeros() == static_cast<long>(s.data.a_rowind.size()) && q.size() == s.data.n &&
                        l.size() == s.data.m && u.size() == s.data.m;
  if (!sizes_ok) {
    impl_->ready = false;
    impl_->info = QpInfo{};
    return false;
  }
  return update_values(P.valuePtr(), q.data(), A.valuePtr(), l.data(), u.data());
}

QpStatus QpSolver::solve() {
  Impl& s = *impl_;
  if (!s.ready) {
    s.info = QpInfo{};
    s.info.status = QpStatus::invalid_input;
    return s.info.status;
  }
  return s.ipm.run(s.info, s.solution);
}

QpStatus QpSolver::solve_warm(const double* x, const double* y, double theta) {
  Impl& s = *impl_;
  if (!s.ready || x == nullptr || y == nullptr || !(theta > 0.0)) return solve();
  const int warm_cap = std::max(10, s.settings.max_iter / 4);
  const QpStatus st = s.ipm.run(s.info, s.solution, x, y, theta, std::min(warm_cap, s.settings.max_iter));
  if (st == QpStatus::solved) {
    s.info.warm_started = true;
    return st;
  }
  const int warm_iterations = s.info.iterations;
  const QpStatus cold = s.ipm.run(s.info, s.solution);
  s.info.iterations += warm_iterations;
  return cold;
}

const QpSolution& QpSolver::solution() const { return impl_->solution; }
const QpInfo& QpSolver::info() const { return impl_->info; }
const QpSettings& QpSolver::settings() const { return impl_->settings; }
int QpSolver::num_variables() const { return impl_->data.n; }
int QpSolver::num_constraints() const { return impl_->data.m; }

}  // namespace vtvl
