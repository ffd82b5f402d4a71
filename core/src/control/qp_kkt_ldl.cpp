// Sparse KKT backend: SuiteSparse AMD ordering + LDL' (symbolic once).
#include <amd.h>

extern "C" {
#include <ldl.h>  // LDL 2.x ships no C++ guards
}

#include <cmath>
#include <stdexcept>
#include <vector>

#include "control/qp_kkt.hpp"

namespace vtvl::qp {

namespace {

class SparseLdl final : public KktFactorisation {
 public:
  void setup(const KktMatrix& K) override {
    dim_ = K.dim;
    perm_.assign(dim_, 0);
    pinv_.assign(dim_, 0);
    if (dim_ > 0) {
      const int rc = amd_order(dim_, K.colptr.data(), K.rowind.data(), perm_.data(), nullptr, nullptr);
      if (rc != AMD_OK && rc != AMD_OK_BUT_JUMBLED) throw std::runtime_error("qp: amd_order failed");
    }
    lp_.assign(dim_ + 1, 0);
    parent_.assign(dim_, 0);
    lnz_.assign(dim_, 0);
    flag_.assign(dim_, 0);
    pattern_.assign(dim_, 0);
    d_.assign(dim_, 0.0);
    y_.assign(dim_, 0.0);
    // LDL takes non-const pointers but does not write the matrix.
    ap_ = const_cast<int*>(K.colptr.data());
    ai_ = const_cast<int*>(K.rowind.data());
    ldl_symbolic(dim_, ap_, ai_, lp_.data(), parent_.data(), lnz_.data(), flag_.data(), perm_.data(), pinv_.data());
    li_.assign(std::max(lp_[dim_], 1), 0);
    lx_.assign(std::max(lp_[dim_], 1), 0.0);
  }

  KktFactorStatus factor(const KktMatrix& K) override {
    if (dim_ == 0) return {};
    const int rank = ldl_numeric(dim_, ap_, ai_, const_cast<double*>(K.val.data()), lp_.data(), parent_.data(),
                                 lnz_.data(), li_.data(), lx_.data(), d_.data(), y_.data(), pattern_.data(),
                                 flag_.data(), perm_.data(), pinv_.data());
    // ldl_numeric stops at the first zero pivot (in the AMD order) and returns its position.
    if (rank != dim_) return {perm_[rank], d_[rank]};
    // The regularised matrix is quasi-definite, so any pivot order is stable
    // in exact arithmetic. A wrong-sign pivot from round-off is accepted
    // (rejecting it and raising the regularisation stalls the method on
    // degenerate LPs, e.g. QSHARE1B); zero or non-finite pivots are not.
    for (int k = 0; k < dim_; ++k)
      if (!std::isfinite(d_[k]) || d_[k] == 0.0) return {perm_[k], d_[k]};
    return {};
  }

  void solve(double* b) override {
    if (dim_ == 0) return;
    ldl_perm(dim_, y_.data(), b, perm_.data());
    ldl_lsolve(dim_, y_.data(), lp_.data(), li_.data(), lx_.data());
    ldl_dsolve(dim_, y_.data(), d_.data());
    ldl_ltsolve(dim_, y_.data(), lp_.data(), li_.data(), lx_.data());
    ldl_permt(dim_, b, y_.data(), perm_.data());
  }

 private:
  int dim_ = 0;
  int* ap_ = nullptr;
  int* ai_ = nullptr;
  std::vector<int> perm_, pinv_, lp_, parent_, lnz_, flag_, pattern_, li_;
  std::vector<double> lx_, d_, y_;
};

}  // namespace

std::unique_ptr<KktFactorisation> make_sparse_ldl_factorisation() { return std::make_unique<SparseLdl>(); }

}  // namespace vtvl::qp
