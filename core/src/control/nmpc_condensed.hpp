// The NMPC's QP in condensed form (full condensing of the multiple-shooting
// QP, as acados/HPIPM's full condensing): the linearised shooting equations
//   dx_0 = x_hat - x_0,   dx_{k+1} = A_k dx_k + B_k dU_{b(k)} + d_k
// give every state step as dx_k = G_k dU + g_k, so the QP keeps only the
// blocked input steps dU (blocks x nu) and d eps. Its rows are the sparse
// QP's rows from row_box on (input box, gimbal rate, soft outputs, eps >= 0)
// in the same order, so their multipliers are shared; the shooting
// multipliers are recovered by the backward recursion of the sparse QP's
// stationarity in dx_k. The expanded (dz, y) then solve the sparse QP, and
// the SQP's merit function and NLP KKT residual work on them unchanged.
//
// Hessian: the dense reduced Hessian over dU (upper triangle, all entries
// kept) plus the slack's diagonal; constraint matrix: a row with a state entry
// of stage k (the soft outputs) against the inputs of all blocks started
// before k (all entries kept), its input and slack entries as in the sparse
// QP. The pattern is fixed at setup, only values change. The sparse layout
// is read generically (state entries of the linear rows, diagonal state
// Hessian); setup() allocates, everything else does not.
#pragma once
#include <vector>

#include "control/nmpc_ocp.hpp"
#include "control/nmpc_prediction.hpp"

namespace vtvl::nmpc {

struct CondensedQp {
  int N = 0;             // horizon
  int nb = 0;            // blocks
  int nU = 0;            // blocked input variables nb nu
  int n = 0;             // QP variables nU + 1
  int m = 0;             // QP rows: those of the sparse QP from row_box on
  int row_offset = 0;    // condensed row i is sparse row row_offset + i
  std::vector<int> cols; // active input columns of G_k (inputs of blocks started before k), size N + 1

  SparseMat P;           // upper triangle: dense over dU, diagonal on eps
  SparseMat A;           // rows as above
  VecX q, l, u;          // gradient and bounds (delta form)

  // A sparse row's state entry a * dx_k(s): condensed, a * (G_k(s, :) dU + g_k(s)).
  struct StateRef {
    int row = 0;    // condensed row
    int k = 0;      // stage
    int s = 0;      // state index
    double a = 0;   // coefficient
    int first = 0;  // ref_index[first + c] = A value index of (row, c), c < cols[k]
  };
  std::vector<StateRef> refs;   // state entries of the rows, read from the sparse A at setup
  std::vector<int> ref_index;   // see StateRef::first
  std::vector<double> a_const;  // constant part of A's values (input and slack entries)
  std::vector<int> p_dense;     // P value index of (i, j), i <= j < nU: [j nU + i]
  MatX pd;                      // Hessian diagonal of the states, nx x (N+1) (zero at k = 0)
  MatX H0;                      // input part of the sparse Hessian (block tridiagonal), nU x nU
  MatX H;                       // reduced Hessian, nU x nU
  std::vector<MatX> G;          // G_k, nx x nU, k = 0..N
  MatX g;                       // g_k, nx x (N+1)
  // Backlash in the prediction: the stage input sensitivity acts through
  // dv_b/dU (lower block-triangular): S_k's input columns already carry
  // dv_b/dU_b, play_B[k] dv_b/dU_j (play_D, as Nmpc::Impl::Vd) adds the
  // gimbal columns of the blocks j < b(k). Null without the backlash.
  const std::vector<PlayB>* play_B = nullptr;
  const MatX* play_D = nullptr;

  // Pattern and constant values from the sparse layout (allocates).
  void setup(const OcpLayout& lay, const NmpcSettings& s);
  // G_k, the reduced Hessian and the soft rows of A from the sensitivities S_k.
  void condense_matrices(const OcpLayout& lay, const std::vector<Sens>& S);
  // g_k, the reduced gradient and the bounds from the sparse QP's vectors
  // (qs gradient, ls/us bounds) and the shooting defects D (nx x N).
  void condense_vectors(const OcpLayout& lay, const std::vector<Sens>& S, const MatX& D, const VecX& qs,
                        const VecX& ls, const VecX& us);
  // The sparse QP's primal step dz and multipliers y from the condensed
  // solution (zc, yc); qs is the sparse QP's gradient.
  void expand(const OcpLayout& lay, const std::vector<Sens>& S, const VecX& qs, const VecX& zc, const VecX& yc,
              VecX& dz, VecX& y) const;
};

}  // namespace vtvl::nmpc
