// Problem data of the QP solver: the stored pattern, raw values, row types
// and the Ruiz-equilibrated copy the interior-point method works on.
#pragma once
#include <vector>

#include "vtvl/qp.hpp"

namespace vtvl::qp {

// How a constraint row l_i <= a_i'x <= u_i is handled.
enum class RowType : unsigned char {
  free,      // both sides infinite: ignored, y_i = 0
  equality,  // l_i == u_i
  lower,     // only l_i finite
  upper,     // only u_i finite
  both,      // both finite, l_i < u_i
};
inline bool has_lower(RowType t) { return t == RowType::lower || t == RowType::both; }
inline bool has_upper(RowType t) { return t == RowType::upper || t == RowType::both; }

// Sizes, patterns, values and scaling of one QP. setup() allocates;
// set_values() and scale() do not.
struct QpData {
  int n = 0;  // number of variables
  int m = 0;  // number of constraint rows

  std::vector<int> p_colptr;    // upper triangle of P: column pointers, size n + 1
  std::vector<int> p_rowind;    // upper triangle of P: row indices
  std::vector<int> p_src;       // input nnz index -> stored index, or -1 for a dropped (strictly lower) entry
  std::vector<double> p_raw;    // unscaled stored values of P
  std::vector<double> p_val;    // scaled values c D P D
  std::vector<int> a_colptr;    // A: column pointers, size n + 1
  std::vector<int> a_rowind;    // A: row indices
  std::vector<double> a_raw;    // unscaled values of A
  std::vector<double> a_val;    // scaled values E A D

  std::vector<double> q_raw;    // unscaled linear cost, size n
  std::vector<double> l_raw;    // unscaled lower bounds (infinite sides as +-inf), size m
  std::vector<double> u_raw;    // unscaled upper bounds, size m
  std::vector<double> q;        // scaled cost c D q
  std::vector<double> l;        // scaled lower bounds E l (finite sides only)
  std::vector<double> u;        // scaled upper bounds E u (finite sides only)
  std::vector<RowType> type;    // row types, size m

  std::vector<double> D;        // variable scaling, size n (x = D x_scaled)
  std::vector<double> E;        // row scaling, size m (A_scaled = E A D)
  double c = 1.0;               // cost scaling (P_scaled = c D P D)
  double infinity = 1e19;       // bound magnitude treated as infinite

  std::vector<double> work_n;   // scratch, size n
  std::vector<double> work_m;   // scratch, size m

  // Copies patterns (upper triangle of P) and allocates; throws InputError.
  void setup(const CscView& P, const CscView& A, double inf);
  // Copies new values (any pointer may be null to keep the old ones);
  // false if a value is non-finite or l > u. No allocation.
  bool set_values(const double* P_values, const double* q_in, const double* A_values, const double* l_in,
                  const double* u_in);
  // Recomputes the scaled copy with `iters` Ruiz passes. No allocation.
  void scale(int iters);

  // y = P x (symmetric, from the scaled upper triangle).
  void p_mul(const double* x, double* y) const;
  // y = A x (scaled).
  void a_mul(const double* x, double* y) const;
  // y = A' x (scaled).
  void at_mul(const double* x, double* y) const;
};

}  // namespace vtvl::qp
