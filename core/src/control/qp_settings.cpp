// QpSettings validation and the string names of the QP enums.
#include <cmath>
#include <string>

#include "vtvl/errors.hpp"
#include "vtvl/qp.hpp"

namespace vtvl {

const char* to_string(QpStatus s) {
  switch (s) {
    case QpStatus::solved: return "solved";
    case QpStatus::max_iter: return "max_iter";
    case QpStatus::primal_infeasible: return "primal_infeasible";
    case QpStatus::dual_infeasible: return "dual_infeasible";
    case QpStatus::numerical_error: return "numerical_error";
    case QpStatus::invalid_input: return "invalid_input";
  }
  return "unknown";
}

const char* to_string(KktBackend b) {
  switch (b) {
    case KktBackend::sparse_ldl: return "sparse_ldl";
    case KktBackend::dense: return "dense";
  }
  return "unknown";
}

namespace {
void require(bool ok, const char* key, const std::string& msg) {
  if (!ok) throw InputError("", std::string("qp_settings.") + key, msg);
}
bool pos(double v) { return std::isfinite(v) && v > 0.0; }
}  // namespace

void QpSettings::validate() const {
  require(std::isfinite(eps_abs) && eps_abs >= 0.0, "eps_abs", "must be finite and >= 0");
  require(std::isfinite(eps_rel) && eps_rel >= 0.0, "eps_rel", "must be finite and >= 0");
  require(eps_abs > 0.0 || eps_rel > 0.0, "eps_abs", "eps_abs and eps_rel cannot both be 0");
  require(max_iter >= 1, "max_iter", "must be >= 1");
  require(pos(eps_primal_inf), "eps_primal_inf", "must be > 0");
  require(pos(eps_dual_inf), "eps_dual_inf", "must be > 0");
  require(pos(reg_primal), "reg_primal", "must be > 0");
  require(pos(reg_dual), "reg_dual", "must be > 0");
  require(pos(reg_max) && reg_max >= reg_primal && reg_max >= reg_dual, "reg_max", "must be >= reg_primal, reg_dual");
  require(refine_steps >= 0, "refine_steps", "must be >= 0");
  require(std::isfinite(refine_tol) && refine_tol >= 0.0, "refine_tol", "must be >= 0");
  require(scaling_iter >= 0, "scaling_iter", "must be >= 0");
  require(step_fraction > 0.0 && step_fraction < 1.0, "step_fraction", "must be in (0, 1)");
  require(pos(infinity), "infinity", "must be > 0");
}

CscView csc_view(const SparseMat& M) {
  CscView v;
  v.rows = static_cast<int>(M.rows());
  v.cols = static_cast<int>(M.cols());
  v.col_ptr = M.outerIndexPtr();
  v.row_ind = M.innerIndexPtr();
  v.values = M.valuePtr();
  return v;
}

}  // namespace vtvl
