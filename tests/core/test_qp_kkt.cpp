// The KKT factorisations (sparse LDL and dense LU) report which pivot broke
// the factorisation down: a diagonal matrix whose zero or non-finite entry is
// known is the independent answer.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include "control/qp_kkt.hpp"

namespace {

using vtvl::qp::KktFactorisation;
using vtvl::qp::KktFactorStatus;
using vtvl::qp::KktMatrix;

// A diagonal K with these entries (CSC, one entry per column).
KktMatrix diagonal(const std::vector<double>& d) {
  KktMatrix K;
  K.dim = static_cast<int>(d.size());
  K.n = K.dim;
  for (int j = 0; j <= K.dim; ++j) K.colptr.push_back(j);
  for (int j = 0; j < K.dim; ++j) {
    K.rowind.push_back(j);
    K.diag.push_back(j);
  }
  K.val = d;
  return K;
}

std::vector<std::unique_ptr<KktFactorisation>> both() {
  std::vector<std::unique_ptr<KktFactorisation>> f;
  f.push_back(vtvl::qp::make_sparse_ldl_factorisation());
  f.push_back(vtvl::qp::make_dense_factorisation());
  return f;
}

TEST(KktFactorisation, ReportsTheZeroPivot) {
  for (auto& f : both()) {
    KktMatrix K = diagonal({2.0, -1.0, 0.0, 3.0});
    f->setup(K);
    const KktFactorStatus st = f->factor(K);
    EXPECT_FALSE(st.ok());
    EXPECT_EQ(st.failed_pivot, 2);
    EXPECT_EQ(st.pivot_value, 0.0);
  }
}

TEST(KktFactorisation, ReportsTheNonFinitePivot) {
  for (auto& f : both()) {
    KktMatrix K = diagonal({2.0, std::numeric_limits<double>::quiet_NaN(), 1.0});
    f->setup(K);
    const KktFactorStatus st = f->factor(K);
    EXPECT_FALSE(st.ok());
    EXPECT_EQ(st.failed_pivot, 1);
    EXPECT_FALSE(std::isfinite(st.pivot_value));
  }
}

TEST(KktFactorisation, RegularMatrixFactorsAndSolves) {
  for (auto& f : both()) {
    KktMatrix K = diagonal({2.0, -4.0, 0.5});
    f->setup(K);
    const KktFactorStatus st = f->factor(K);
    EXPECT_TRUE(st.ok());
    EXPECT_EQ(st.failed_pivot, -1);
    double b[3] = {1.0, 1.0, 1.0};
    f->solve(b);
    EXPECT_DOUBLE_EQ(b[0], 0.5);
    EXPECT_DOUBLE_EQ(b[1], -0.25);
    EXPECT_DOUBLE_EQ(b[2], 2.0);
  }
}

}  // namespace
