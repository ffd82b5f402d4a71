// Full condensing of the NMPC's multiple-shooting QP (see nmpc_condensed.hpp).
#include "control/nmpc_condensed.hpp"

#include <algorithm>
#include <stdexcept>

namespace vtvl::nmpc {

namespace {
using Triplet = Eigen::Triplet<double, int>;

int find_value(const SparseMat& M, int row, int col) {
  const int* outer = M.outerIndexPtr();
  const int* inner = M.innerIndexPtr();
  const int* it = std::lower_bound(inner + outer[col], inner + outer[col + 1], row);
  if (it == inner + outer[col + 1] || *it != row) throw std::logic_error("condensed QP: entry not in pattern");
  return static_cast<int>(it - inner);
}
}  // namespace

void CondensedQp::setup(const OcpLayout& lay, const NmpcSettings&) {
  N = lay.N;
  nb = lay.nb;
  nU = nb * kNu;
  n = nU + 1;
  row_offset = lay.row_box;
  m = lay.m - row_offset;
  cols.assign(N + 1, 0);
  for (int k = 1; k <= N; ++k) cols[k] = kNu * (lay.block_of[k - 1] + 1);

  // Sparse variable -> stage/state, or condensed column.
  std::vector<int> var_stage(lay.n, -1), var_state(lay.n, -1), var_col(lay.n, -1);
  for (int k = 0; k <= N; ++k)
    for (int s = 0; s < kNx; ++s) {
      var_stage[lay.x_off[k] + s] = k;
      var_state[lay.x_off[k] + s] = s;
    }
  for (int b = 0; b < nb; ++b)
    for (int j = 0; j < kNu; ++j) var_col[lay.u_off[b] + j] = b * kNu + j;
  var_col[lay.eps_off] = nU;

  // Hessian: diagonal on the states (stage by stage), the rest between inputs and slack.
  pd.setZero(kNx, N + 1);
  H0.setZero(nU, nU);
  double p_eps = 0;
  {
    const int* outer = lay.P.outerIndexPtr();
    const int* inner = lay.P.innerIndexPtr();
    const double* val = lay.P.valuePtr();
    for (int j = 0; j < lay.n; ++j)
      for (int p = outer[j]; p < outer[j + 1]; ++p) {
        const int i = inner[p];
        if (var_stage[i] >= 0 || var_stage[j] >= 0) {
          if (i != j) throw std::logic_error("condensed QP: state Hessian must be diagonal");
          pd(var_state[j], var_stage[j]) += val[p];
        } else if (var_col[i] == nU || var_col[j] == nU) {
          if (i != j) throw std::logic_error("condensed QP: slack coupled in the Hessian");
          p_eps += val[p];
        } else {
          const int ci = var_col[i], cj = var_col[j];
          H0(std::min(ci, cj), std::max(ci, cj)) += val[p];
        }
      }
  }
  H0.triangularView<Eigen::StrictlyLower>() = H0.transpose().triangularView<Eigen::StrictlyLower>();
  H = H0;

  // Constraint rows from row_box on: state entries become references, input
  // and slack entries stay. The shooting rows must not reach there.
  std::vector<Triplet> ta;
  refs.clear();
  {
    const int* outer = lay.A.outerIndexPtr();
    const int* inner = lay.A.innerIndexPtr();
    const double* val = lay.A.valuePtr();
    for (int j = 0; j < lay.n; ++j)
      for (int p = outer[j]; p < outer[j + 1]; ++p) {
        const int r = inner[p];
        if (r < row_offset) continue;
        if (lay.row_nonlinear[r]) throw std::logic_error("condensed QP: nonlinear row after the shooting rows");
        const int i = r - row_offset;
        if (var_stage[j] >= 0) {
          StateRef ref;
          ref.row = i;
          ref.k = var_stage[j];
          ref.s = var_state[j];
          ref.a = val[p];
          refs.push_back(ref);
          for (int c = 0; c < cols[ref.k]; ++c) ta.emplace_back(i, c, 0.0);
        } else {
          ta.emplace_back(i, var_col[j], val[p]);
        }
      }
  }
  A.resize(m, n);
  A.setFromTriplets(ta.begin(), ta.end());  // duplicates summed: constant parts add up, references add zeros
  A.makeCompressed();
  a_const.assign(A.valuePtr(), A.valuePtr() + A.nonZeros());
  ref_index.clear();
  for (StateRef& ref : refs) {
    ref.first = static_cast<int>(ref_index.size());
    for (int c = 0; c < cols[ref.k]; ++c) ref_index.push_back(find_value(A, ref.row, c));
  }

  // Hessian pattern: dense upper triangle over the inputs, slack diagonal.
  std::vector<Triplet> tp;
  for (int j = 0; j < nU; ++j)
    for (int i = 0; i <= j; ++i) tp.emplace_back(i, j, H0(i, j));
  tp.emplace_back(nU, nU, p_eps);
  P.resize(n, n);
  P.setFromTriplets(tp.begin(), tp.end());
  P.makeCompressed();
  p_dense.assign(static_cast<size_t>(nU) * nU, -1);
  for (int j = 0; j < nU; ++j)
    for (int i = 0; i <= j; ++i) p_dense[static_cast<size_t>(j) * nU + i] = find_value(P, i, j);

  G.assign(N + 1, MatX::Zero(kNx, nU));
  g.setZero(kNx, N + 1);
  q.setZero(n);
  l.setZero(m);
  u.setZero(m);
}

void CondensedQp::condense_matrices(const OcpLayout& lay, const std::vector<Sens>& S) {
  // G_{k+1} = A_k G_k + B_k E_b(k), only the columns of the blocks started so far.
  G[0].setZero();
  for (int k = 0; k < N; ++k) {
    const auto Ak = S[k].leftCols<kNx>();
    const int c0 = cols[k];
    MatX& Gn = G[k + 1];
    for (int c = 0; c < c0; ++c) Gn.col(c).noalias() = Ak * G[k].col(c);
    for (int c = c0; c < nU; ++c) Gn.col(c).setZero();
    const int b = lay.block_of[k];
    Gn.middleCols<kNu>(kNu * b) += S[k].rightCols<kNu>();
    if (play_B != nullptr)
      for (int j = 0; j < b; ++j)
        for (int i = 0; i < 3; ++i)
          Gn.col(kNu * j + iu::gimbal + i) += (*play_D)(i, b * nb + j) * (*play_B)[k].col(i);
  }
  // Reduced Hessian: H0 + sum_k G_k' diag(pd_k) G_k (upper triangle).
  H = H0;
  for (int k = 1; k <= N; ++k) {
    const int ck = cols[k];
    for (int s = 0; s < kNx; ++s) {
      const double w = pd(s, k);
      if (w == 0.0) continue;
      const MatX& Gk = G[k];
      for (int j = 0; j < ck; ++j) {
        const double wj = w * Gk(s, j);
        for (int i = 0; i <= j; ++i) H(i, j) += wj * Gk(s, i);
      }
    }
  }
  double* pv = P.valuePtr();
  for (int j = 0; j < nU; ++j)
    for (int i = 0; i <= j; ++i) pv[p_dense[static_cast<size_t>(j) * nU + i]] = H(i, j);
  // Constraint rows: constant part plus a G_k(s, :) per state reference.
  double* av = A.valuePtr();
  std::copy(a_const.begin(), a_const.end(), av);
  for (const StateRef& ref : refs) {
    const MatX& Gk = G[ref.k];
    const int* idx = ref_index.data() + ref.first;
    for (int c = 0; c < cols[ref.k]; ++c) av[idx[c]] += ref.a * Gk(ref.s, c);
  }
}

void CondensedQp::condense_vectors(const OcpLayout& lay, const std::vector<Sens>& S, const MatX& D,
                                   const VecX& qs, const VecX& ls, const VecX& us) {
  // g_0 = x_hat - x_0 (the initial-value rows), g_{k+1} = A_k g_k + d_k.
  g.col(0) = ls.segment<kNx>(lay.row_init);
  State gk;
  for (int k = 0; k < N; ++k) {
    gk.noalias() = S[k].leftCols<kNx>() * g.col(k);
    g.col(k + 1) = gk + D.col(k);
  }
  // Reduced gradient: q_U + sum_k G_k' (pd_k o g_k + q_xk).
  for (int b = 0; b < nb; ++b) q.segment<kNu>(b * kNu) = qs.segment<kNu>(lay.u_off[b]);
  q(nU) = qs(lay.eps_off);
  State w;
  for (int k = 1; k <= N; ++k) {
    w = pd.col(k).cwiseProduct(g.col(k)) + qs.segment<kNx>(lay.x_off[k]);
    const int ck = cols[k];
    for (int c = 0; c < ck; ++c) q(c) += G[k].col(c).dot(w);
  }
  // Bounds: the sparse ones shifted by the rows' affine state part.
  l = ls.tail(m);
  u = us.tail(m);
  for (const StateRef& ref : refs) {
    const double shift = ref.a * g(ref.s, ref.k);
    if (l(ref.row) > -0.5 * kInf) l(ref.row) -= shift;
    if (u(ref.row) < 0.5 * kInf) u(ref.row) -= shift;
  }
}

void CondensedQp::expand(const OcpLayout& lay, const std::vector<Sens>& S, const VecX& qs, const VecX& zc,
                         const VecX& yc, VecX& dz, VecX& y) const {
  for (int k = 0; k <= N; ++k) {
    State dx = g.col(k);
    for (int c = 0; c < cols[k]; ++c) dx += zc(c) * G[k].col(c);
    dz.segment<kNx>(lay.x_off[k]) = dx;
  }
  for (int b = 0; b < nb; ++b) dz.segment<kNu>(lay.u_off[b]) = zc.segment<kNu>(b * kNu);
  dz(lay.eps_off) = zc(nU);

  // Multipliers: the condensed rows' own; the shooting rows' from
  // stationarity of the sparse QP in dx_k, backwards:
  //   y_dyn,k-1 = P_k dx_k + q_xk + A_k' y_dyn,k + C_k' y_rows,k,  y_dyn,N = 0,
  //   y_init = -A_0' y_dyn,0.
  y.tail(m) = yc;
  State lam = State::Zero(), v;
  for (int k = N; k >= 1; --k) {
    v = pd.col(k).cwiseProduct(dz.segment<kNx>(lay.x_off[k])) + qs.segment<kNx>(lay.x_off[k]);
    if (k < N) v.noalias() += S[k].leftCols<kNx>().transpose() * lam;
    for (const StateRef& ref : refs)
      if (ref.k == k) v(ref.s) += ref.a * yc(ref.row);
    lam = v;
    y.segment<kNx>(lay.row_dyn + (k - 1) * kNx) = lam;
  }
  y.segment<kNx>(lay.row_init).noalias() = -(S[0].leftCols<kNx>().transpose() * lam);
}

}  // namespace vtvl::nmpc
