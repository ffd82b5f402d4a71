// The KKT matrix of the QP interior-point method and the narrow interface of
// its linear-algebra backends.
//
//   K = [ P + rho I      A'          ]   (n + m square, symmetric, stored in
//       [ A          -(W + delta I)  ]    full in CSC so any ordering works)
#pragma once
#include <memory>
#include <vector>

#include "control/qp_data.hpp"

namespace vtvl::qp {

// Fixed pattern of K with index maps from P and A entries into its values.
struct KktMatrix {
  int n = 0;                  // variables (size of the (1,1) block)
  int m = 0;                  // constraint rows (size of the (2,2) block)
  int dim = 0;                // n + m
  std::vector<int> colptr;    // CSC column pointers, size dim + 1
  std::vector<int> rowind;    // CSC row indices (both triangles)
  std::vector<double> val;    // numeric values, overwritten every iteration
  std::vector<int> diag;      // position of K(k, k), size dim
  std::vector<int> p_upper;   // stored P entry (r, c) -> position of K(r, c)
  std::vector<int> p_lower;   // stored P entry (r, c) -> position of K(c, r)
  std::vector<int> a_lower;   // A entry (i, j) -> position of K(n + i, j)
  std::vector<int> a_upper;   // A entry (i, j) -> position of K(j, n + i)

  // Builds the pattern and the maps from the data's patterns (allocates).
  void setup(const QpData& d);
  // y = K x with the current values.
  void multiply(const double* x, double* y) const;
};

// Outcome of a numeric factorisation: which pivot broke it down, if one did.
struct KktFactorStatus {
  int failed_pivot = -1;      // row/column of K (unpermuted) whose pivot was zero or non-finite; -1: none
  double pivot_value = 0.0;   // that pivot's value (0 or non-finite)
  bool ok() const { return failed_pivot < 0; }
};

// A factorisation of K (the implementation chosen by QpSettings::kkt_backend).
// setup() may allocate; factor() and solve() must not.
class KktFactorisation {
 public:
  virtual ~KktFactorisation() = default;
  // Analyses the pattern (ordering, symbolic factorisation).
  virtual void setup(const KktMatrix& K) = 0;
  // Numeric factorisation of K's current values; reports the first zero or
  // non-finite pivot (the caller then raises the regularisation).
  virtual KktFactorStatus factor(const KktMatrix& K) = 0;
  // Overwrites b (size dim) with K^{-1} b using the last factorisation.
  virtual void solve(double* b) = 0;
};

std::unique_ptr<KktFactorisation> make_sparse_ldl_factorisation();
std::unique_ptr<KktFactorisation> make_dense_factorisation();

}  // namespace vtvl::qp
