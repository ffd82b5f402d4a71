// The NMPC's QP in multiple-shooting form: variable and row layout, the
// constant Hessian and the pattern of the constraint matrix with the maps from
// the shooting sensitivities into its values. Built once in setup.
//
// Variables (time order): x_0, [U_0], x_1, ..., x_N with each block input U_b
// after the state at its first step, then eps. Rows: initial value (nx),
// shooting k = 0..N-1 (nx each), input box per block (nu), gimbal rate per
// block (3), soft outputs k = 1..N (11 each: 3+3 body rate, 1 p_down, 2+2
// horizontal velocity), eps >= 0 (1).
#pragma once
#include <vector>

#include "control/nmpc_prediction.hpp"
#include "vtvl/nmpc.hpp"

namespace vtvl::nmpc {

constexpr int kSoftRows = 11;   // soft-output rows per stage
constexpr int kRateRows = 3;    // gimbal-rate rows per block
constexpr double kInf = 1e20;   // infinite bound (above QpSettings::infinity)

struct OcpLayout {
  int N = 0;                        // horizon
  int nb = 0;                       // blocks
  int n = 0;                        // QP variables
  int m = 0;                        // QP rows
  std::vector<int> block_of;        // block of step k, size N
  std::vector<int> block_start;     // first step of block b, size nb
  std::vector<int> block_len;       // steps in block b (the last one extended to N), size nb
  std::vector<int> x_off;           // first variable of x_k, size N + 1
  std::vector<int> u_off;           // first variable of U_b, size nb
  int eps_off = 0;                  // variable of eps
  int row_init = 0;                 // first initial-value row
  int row_dyn = 0;                  // first shooting row (k-th at row_dyn + k nx)
  int row_box = 0;                  // first input-box row (b-th at row_box + b nu)
  int row_rate = 0;                 // first gimbal-rate row (b-th at row_rate + 3 b)
  int row_soft = 0;                 // first soft row (stage k = 1..N at row_soft + (k-1) 11)
  int row_eps = 0;                  // eps >= 0 row

  std::vector<int> sens_rows;       // pattern of S = [dF/dx dF/du]: row of entry e
  std::vector<int> sens_cols;       // column (0..nx+nu-1) of entry e
  std::vector<int> sens_index;      // A value index of entry e at stage k: [k * entries + e]

  SparseMat P;                      // constant Gauss-Newton Hessian (upper triangle)
  SparseMat A;                      // constraint matrix; shooting values replaced per linearisation
  std::vector<int> row_nonlinear;   // 1 for shooting rows, 0 for linear rows (merit bookkeeping)

  // Backlash in the prediction (NmpcSettings::prediction_backlash): shooting
  // row k also depends on the gimbal inputs of the blocks j < b(k) through
  // the play; entry e of stage k: row play_rows[e], gimbal axis play_axis[e],
  // block play_block[e], A value index play_index[e], e in [play_first[k], play_first[k+1]).
  bool play = false;
  std::vector<int> play_first, play_rows, play_axis, play_block, play_index;

  // Builds everything; `probe` gives the sensitivity pattern (union over random points).
  void setup(const NmpcSettings& s, const Prediction& probe, unsigned seed = 12345);
  // Writes the sensitivities of stage k into the values of A (with the play:
  // the input columns already times dv_b/dU_b).
  void set_sensitivity(int k, const Sens& S);
  // The play's entries of stage k: Bg(r, i) dv_b/dU_j(i), Vd as Nmpc::Impl::Vd.
  void set_play_sensitivity(int k, const PlayB& Bg, const MatX& Vd);
};

}  // namespace vtvl::nmpc
