// Dense KKT backend: the same matrix factorised by Eigen's partial-pivoting
// LU. The test oracle of the sparse backend; only for small problems.
#include <Eigen/Dense>
#include <cmath>

#include "control/qp_kkt.hpp"

namespace vtvl::qp {

namespace {

class DenseLu final : public KktFactorisation {
 public:
  void setup(const KktMatrix& K) override {
    dim_ = K.dim;
    mat_.setZero(dim_, dim_);
    lu_ = Eigen::PartialPivLU<Eigen::MatrixXd>(dim_);
    rhs_.setZero(dim_);
    sol_.setZero(dim_);
  }

  KktFactorStatus factor(const KktMatrix& K) override {
    if (dim_ == 0) return {};
    mat_.setZero();
    for (int j = 0; j < dim_; ++j)
      for (int k = K.colptr[j]; k < K.colptr[j + 1]; ++k) mat_(K.rowind[k], j) = K.val[k];
    lu_.compute(mat_);
    const Eigen::MatrixXd& f = lu_.matrixLU();
    for (int k = 0; k < dim_; ++k)
      if (!std::isfinite(f(k, k)) || f(k, k) == 0.0) return {k, f(k, k)};  // column k of K (LU pivots rows only)
    return {};
  }

  void solve(double* b) override {
    if (dim_ == 0) return;
    rhs_ = Eigen::Map<Eigen::VectorXd>(b, dim_);
    sol_.noalias() = lu_.solve(rhs_);
    Eigen::Map<Eigen::VectorXd>(b, dim_) = sol_;
  }

 private:
  int dim_ = 0;
  Eigen::MatrixXd mat_;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu_;
  Eigen::VectorXd rhs_, sol_;
};

}  // namespace

std::unique_ptr<KktFactorisation> make_dense_factorisation() { return std::make_unique<DenseLu>(); }

}  // namespace vtvl::qp
