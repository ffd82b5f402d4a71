// Layout, constant Hessian and constraint pattern of the NMPC's QP (see nmpc_ocp.hpp).
#include "control/nmpc_ocp.hpp"

#include <algorithm>
#include <random>

#include "vtvl/quaternion.hpp"

namespace vtvl::nmpc {

namespace {

using Triplet = Eigen::Triplet<double, int>;

// The structural pattern of the sensitivities: union of the nonzeros at a few
// random points (the pattern of the RK4 map is that of the model's
// dependency graph closed over the stages; random points avoid accidental zeros).
Eigen::Matrix<bool, kNx, kNx + kNu> sensitivity_pattern(const Prediction& probe, unsigned seed) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  Eigen::Matrix<bool, kNx, kNx + kNu> mask;
  mask.setConstant(false);
  for (int trial = 0; trial < 4; ++trial) {
    State x;
    Vec4 q(U(gen), U(gen), U(gen), U(gen));
    q.normalize();
    x.segment<4>(ix::q) = q;
    for (int i = 0; i < 3; ++i) {
      x(ix::omega + i) = 0.5 * U(gen);
      x(ix::pos + i) = 3.0 * U(gen);
      x(ix::vel + i) = 2.0 * U(gen);
      x(ix::gimbal + i) = 0.2 * U(gen);
      x(ix::gimbal_rate + i) = U(gen);
    }
    x(ix::throttle) = 0.75 + 0.2 * U(gen);
    x(ix::throttle_rate) = 0.3 * U(gen);
    Input u(0.1 * U(gen), 0.2 * U(gen), 0.2 * U(gen), 0.75 + 0.2 * U(gen));
    State xn;
    Sens S;
    probe.simulate_with_sensitivity(x, u, xn, S);
    for (int r = 0; r < kNx; ++r)
      for (int c = 0; c < kNx + kNu; ++c)
        if (S(r, c) != 0.0) mask(r, c) = true;
  }
  for (int i = 0; i < kNx; ++i) mask(i, i) = true;
  return mask;
}

}  // namespace

void OcpLayout::setup(const NmpcSettings& s, const Prediction& probe, unsigned seed) {
  N = s.horizon;
  nb = static_cast<int>(s.control_horizon_blocks.size());
  play = s.prediction_backlash;
  block_of.assign(N, 0);
  block_start.assign(nb, 0);
  block_len.assign(nb, 0);
  int k0 = 0;
  for (int b = 0; b < nb; ++b) {
    block_start[b] = k0;
    const int len = (b == nb - 1) ? N - k0 : s.control_horizon_blocks[b];  // the last block extends to N
    block_len[b] = len;
    for (int k = k0; k < k0 + len; ++k) block_of[k] = b;
    k0 += len;
  }

  // Variables in time order.
  x_off.assign(N + 1, 0);
  u_off.assign(nb, 0);
  int v = 0;
  for (int k = 0; k <= N; ++k) {
    x_off[k] = v;
    v += kNx;
    if (k < N && block_start[block_of[k]] == k) {
      u_off[block_of[k]] = v;
      v += kNu;
    }
  }
  eps_off = v++;
  n = v;

  row_init = 0;
  row_dyn = kNx;
  row_box = row_dyn + N * kNx;
  row_rate = row_box + nb * kNu;
  row_soft = row_rate + nb * kRateRows;
  row_eps = row_soft + N * kSoftRows;
  m = row_eps + 1;
  row_nonlinear.assign(m, 0);
  for (int r = row_dyn; r < row_box; ++r) row_nonlinear[r] = 1;

  // Hessian of the cost (constant: y and u enter linearly). Cost terms are
  // w z^2, so P = 2 w.
  const NmpcWeights& w = s.weights;
  Eigen::Matrix<double, kNy, 1> qy;
  qy << w.omega, w.position, w.velocity;
  const Vec4 ru(w.input_gimbal(0), w.input_gimbal(1), w.input_gimbal(2), w.input_throttle);
  const Vec4 rdu(w.rate_gimbal(0), w.rate_gimbal(1), w.rate_gimbal(2), w.rate_throttle);
  std::vector<Triplet> tp;
  for (int k = 1; k <= N; ++k)
    for (int i = 0; i < kNy; ++i) tp.emplace_back(x_off[k] + ix::omega + i, x_off[k] + ix::omega + i, 2.0 * qy(i));
  for (int b = 0; b < nb; ++b) {
    for (int j = 0; j < kNu; ++j) {
      const double diag = 2.0 * (block_len[b] * ru(j) + rdu(j) + (b + 1 < nb ? rdu(j) : 0.0));
      tp.emplace_back(u_off[b] + j, u_off[b] + j, diag);
      if (b > 0) tp.emplace_back(u_off[b - 1] + j, u_off[b] + j, -2.0 * rdu(j));
    }
  }
  tp.emplace_back(eps_off, eps_off, 2.0 * w.slack);
  P.resize(n, n);
  P.setFromTriplets(tp.begin(), tp.end());
  P.makeCompressed();

  // Constraint matrix.
  const auto mask = sensitivity_pattern(probe, seed);
  sens_rows.clear();
  sens_cols.clear();
  for (int c = 0; c < kNx + kNu; ++c)
    for (int r = 0; r < kNx; ++r)
      if (mask(r, c)) {
        sens_rows.push_back(r);
        sens_cols.push_back(c);
      }
  const int ne = static_cast<int>(sens_rows.size());
  std::vector<Triplet> ta;
  for (int i = 0; i < kNx; ++i) ta.emplace_back(row_init + i, x_off[0] + i, 1.0);
  for (int k = 0; k < N; ++k) {
    const int r0 = row_dyn + k * kNx;
    for (int e = 0; e < ne; ++e) {
      const int c = sens_cols[e];
      const int col = c < kNx ? x_off[k] + c : u_off[block_of[k]] + (c - kNx);
      ta.emplace_back(r0 + sens_rows[e], col, 1.0);
    }
    for (int i = 0; i < kNx; ++i) ta.emplace_back(r0 + i, x_off[k + 1] + i, -1.0);
    if (play)
      for (int j = 0; j < block_of[k]; ++j)
        for (int i = 0; i < 3; ++i)
          for (int r = 0; r < kNx; ++r)
            if (mask(r, kNx + iu::gimbal + i)) ta.emplace_back(r0 + r, u_off[j] + iu::gimbal + i, 0.0);
  }
  for (int b = 0; b < nb; ++b) {
    for (int j = 0; j < kNu; ++j) ta.emplace_back(row_box + b * kNu + j, u_off[b] + j, 1.0);
    for (int j = 0; j < kRateRows; ++j) {
      ta.emplace_back(row_rate + b * kRateRows + j, u_off[b] + j, 1.0);
      if (b > 0) ta.emplace_back(row_rate + b * kRateRows + j, u_off[b - 1] + j, -1.0);
    }
  }
  for (int k = 1; k <= N; ++k) {
    const int r0 = row_soft + (k - 1) * kSoftRows;
    const int xo = x_off[k];
    for (int i = 0; i < 3; ++i) {
      ta.emplace_back(r0 + i, xo + ix::omega + i, 1.0);       // omega - eps <= hi
      ta.emplace_back(r0 + i, eps_off, -1.0);
      ta.emplace_back(r0 + 3 + i, xo + ix::omega + i, 1.0);   // omega + eps >= lo
      ta.emplace_back(r0 + 3 + i, eps_off, 1.0);
    }
    ta.emplace_back(r0 + 6, xo + ix::pos + 2, 1.0);           // p_down - eps <= max
    ta.emplace_back(r0 + 6, eps_off, -1.0);
    for (int i = 0; i < 2; ++i) {
      ta.emplace_back(r0 + 7 + i, xo + ix::vel + i, 1.0);     // v - eps <= hi
      ta.emplace_back(r0 + 7 + i, eps_off, -1.0);
      ta.emplace_back(r0 + 9 + i, xo + ix::vel + i, 1.0);     // v + eps >= lo
      ta.emplace_back(r0 + 9 + i, eps_off, 1.0);
    }
  }
  ta.emplace_back(row_eps, eps_off, 1.0);
  A.resize(m, n);
  A.setFromTriplets(ta.begin(), ta.end());
  A.makeCompressed();

  // Value index of every sensitivity entry.
  sens_index.assign(static_cast<size_t>(N) * ne, -1);
  const int* outer = A.outerIndexPtr();
  const int* inner = A.innerIndexPtr();
  for (int k = 0; k < N; ++k) {
    const int r0 = row_dyn + k * kNx;
    for (int e = 0; e < ne; ++e) {
      const int c = sens_cols[e];
      const int col = c < kNx ? x_off[k] + c : u_off[block_of[k]] + (c - kNx);
      const int row = r0 + sens_rows[e];
      const int* it = std::lower_bound(inner + outer[col], inner + outer[col + 1], row);
      sens_index[static_cast<size_t>(k) * ne + e] = static_cast<int>(it - inner);
    }
  }
  play_first.assign(N + 1, 0);
  play_rows.clear();
  play_axis.clear();
  play_block.clear();
  play_index.clear();
  for (int k = 0; k < N; ++k) {
    play_first[k] = static_cast<int>(play_rows.size());
    if (!play) continue;
    const int r0 = row_dyn + k * kNx;
    for (int j = 0; j < block_of[k]; ++j)
      for (int i = 0; i < 3; ++i)
        for (int r = 0; r < kNx; ++r) {
          if (!mask(r, kNx + iu::gimbal + i)) continue;
          const int col = u_off[j] + iu::gimbal + i;
          const int* it = std::lower_bound(inner + outer[col], inner + outer[col + 1], r0 + r);
          play_rows.push_back(r);
          play_axis.push_back(i);
          play_block.push_back(j);
          play_index.push_back(static_cast<int>(it - inner));
        }
  }
  play_first[N] = static_cast<int>(play_rows.size());
  // Start values: the probe's pattern at hover is fine for the first factorisation analysis.
  const State xh = probe.model->hover_state(probe.mp.mass_kg);
  const Input uh(0, 0, 0, probe.model->hover_trim(probe.mp.mass_kg).throttle_ratio);
  State xn;
  Sens S;
  probe.simulate_with_sensitivity(xh, uh, xn, S);
  for (int k = 0; k < N; ++k) set_sensitivity(k, S);
}

void OcpLayout::set_play_sensitivity(int k, const PlayB& Bg, const MatX& Vd) {
  double* val = A.valuePtr();
  const int b = block_of[k];
  for (int e = play_first[k]; e < play_first[k + 1]; ++e)
    val[play_index[e]] = Bg(play_rows[e], play_axis[e]) * Vd(play_axis[e], b * nb + play_block[e]);
}

void OcpLayout::set_sensitivity(int k, const Sens& S) {
  const int ne = static_cast<int>(sens_rows.size());
  double* val = A.valuePtr();
  const int* idx = sens_index.data() + static_cast<size_t>(k) * ne;
  for (int e = 0; e < ne; ++e) val[idx[e]] = S(sens_rows[e], sens_cols[e]);
}

}  // namespace vtvl::nmpc
