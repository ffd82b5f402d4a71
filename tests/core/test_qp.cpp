// Tests of the QP solver: random OCP-shaped QPs (sparse vs dense backend and
// independent KKT checks), infeasibility detection, update_values, settings,
// and zero heap allocation inside solve().
#include <SuiteSparse_config.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>
#include <random>
#include <vector>

#include "vtvl/errors.hpp"
#include "vtvl/qp.hpp"

// ---- allocation counter: global operator new/delete and SuiteSparse's allocator ----
namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocs{0};
void* counted_malloc(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(n == 0 ? 1 : n);
}
void* ss_malloc(std::size_t n) { return counted_malloc(n); }
void* ss_calloc(std::size_t n, std::size_t s) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
  return std::calloc(n, s);
}
void* ss_realloc(void* p, std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
  return std::realloc(p, n);
}
void ss_free(void* p) { std::free(p); }
}  // namespace

// GCC flags free() of operator-new memory once inlined; the pairing is ours.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  void* p = counted_malloc(n);
  if (!p) throw std::bad_alloc();
  return p;
}
void* operator new[](std::size_t n) {
  void* p = counted_malloc(n);
  if (!p) throw std::bad_alloc();
  return p;
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return counted_malloc(n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return counted_malloc(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace {

using vtvl::QpSettings;
using vtvl::QpSolver;
using vtvl::QpStatus;
using vtvl::SparseMat;
using vtvl::VecX;
constexpr double kInf = std::numeric_limits<double>::infinity();

struct Qp {
  SparseMat P, A;  // P full symmetric
  VecX q, l, u;
};

SparseMat from_triplets(int rows, int cols, const std::vector<Eigen::Triplet<double>>& t) {
  SparseMat M(rows, cols);
  M.setFromTriplets(t.begin(), t.end());
  M.makeCompressed();
  return M;
}

// Random strictly convex OCP-shaped QP: z = (x_0..x_N, u_0..u_{N-1}),
// x_0 = x_init, x_{k+1} = A_k x_k + B_k u_k, dense stage cost blocks, box
// bounds on every variable (some one-sided or infinite) and a few free rows.
// Feasible by construction: the boxes contain a simulated trajectory.
Qp random_ocp(std::mt19937& gen) {
  std::uniform_int_distribution<int> nxd(2, 6), nud(1, 3), Nd(2, 8);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> un(0.0, 1.0);
  const int nx = nxd(gen), nu = nud(gen), N = Nd(gen);
  const int nz = (N + 1) * nx + N * nu, neq = (N + 1) * nx;
  const int nfree = 2, m = neq + nz + nfree;
  auto xi = [&](int k) { return k * nx; };
  auto ui = [&](int k) { return (N + 1) * nx + k * nu; };
  std::vector<Eigen::Triplet<double>> pt, at;
  auto add_block = [&](int off, int sz) {
    Eigen::MatrixXd M = Eigen::MatrixXd::NullaryExpr(sz, sz, [&]() { return g(gen); });
    Eigen::MatrixXd H = M * M.transpose() / sz + 0.1 * Eigen::MatrixXd::Identity(sz, sz);
    for (int i = 0; i < sz; ++i)
      for (int j = 0; j < sz; ++j) pt.emplace_back(off + i, off + j, H(i, j));
  };
  for (int k = 0; k <= N; ++k) add_block(xi(k), nx);
  for (int k = 0; k < N; ++k) add_block(ui(k), nu);
  VecX z(nz);
  for (int k = 0; k < N; ++k)
    for (int j = 0; j < nu; ++j) z[ui(k) + j] = 0.5 * g(gen);
  for (int i = 0; i < nx; ++i) {
    z[xi(0) + i] = 0.5 * g(gen);
    at.emplace_back(i, xi(0) + i, 1.0);
  }
  for (int k = 0; k < N; ++k) {
    const Eigen::MatrixXd Ak = Eigen::MatrixXd::Identity(nx, nx) +
                               0.3 * Eigen::MatrixXd::NullaryExpr(nx, nx, [&]() { return g(gen); });
    const Eigen::MatrixXd Bk = 0.5 * Eigen::MatrixXd::NullaryExpr(nx, nu, [&]() { return g(gen); });
    z.segment(xi(k + 1), nx) = Ak * z.segment(xi(k), nx) + Bk * z.segment(ui(k), nu);
    for (int i = 0; i < nx; ++i) {
      const int row = (k + 1) * nx + i;
      at.emplace_back(row, xi(k + 1) + i, -1.0);
      for (int j = 0; j < nx; ++j) at.emplace_back(row, xi(k) + j, Ak(i, j));
      for (int j = 0; j < nu; ++j) at.emplace_back(row, ui(k) + j, Bk(i, j));
    }
  }
  VecX c(nz);
  for (int j = 0; j < nz; ++j) {
    c[j] = 1.0 + 0.5 * un(gen);
    at.emplace_back(neq + j, j, c[j]);
  }
  for (int r = 0; r < nfree; ++r)
    for (int j = r; j < nz; j += 3) at.emplace_back(neq + nz + r, j, g(gen));
  Qp p;
  p.P = from_triplets(nz, nz, pt);
  p.A = from_triplets(m, nz, at);
  p.q = VecX::NullaryExpr(nz, [&]() { return 3.0 * g(gen); });
  p.l.resize(m);
  p.u.resize(m);
  for (int i = 0; i < nx; ++i) p.l[i] = p.u[i] = z[xi(0) + i];
  for (int i = nx; i < neq; ++i) p.l[i] = p.u[i] = 0.0;
  for (int j = 0; j < nz; ++j) {
    const double w = un(gen);
    double lo = c[j] * (z[j] - 0.05 - un(gen)), up = c[j] * (z[j] + 0.05 + un(gen));
    if (w < 0.1)
      lo = -kInf;
    else if (w < 0.2)
      up = 1e20;
    else if (w < 0.25)
      lo = -1e20, up = kInf;
    p.l[neq + j] = lo;
    p.u[neq + j] = up;
  }
  for (int r = 0; r < nfree; ++r) {
    p.l[neq + nz + r] = -kInf;
    p.u[neq + nz + r] = kInf;
  }
  return p;
}

// KKT conditions of (x, y) computed from the raw data.
struct Kkt {
  double stationarity = 0, primal = 0, complementarity = 0, sign = 0;
};
Kkt kkt_conditions(const Qp& p, const VecX& x, const VecX& y) {
  Kkt k;
  const VecX Ax = p.A * x;
  const VecX r = p.P * x + p.q + p.A.transpose() * y;
  k.stationarity = r.lpNorm<Eigen::Infinity>();
  for (int i = 0; i < p.A.rows(); ++i) {
    const bool fl = p.l[i] > -1e19, fu = p.u[i] < 1e19;
    if (fl) k.primal = std::max(k.primal, p.l[i] - Ax[i]);
    if (fu) k.primal = std::max(k.primal, Ax[i] - p.u[i]);
    const double yp = std::max(y[i], 0.0), ym = std::max(-y[i], 0.0);
    if (fu) k.complementarity = std::max(k.complementarity, yp * std::abs(p.u[i] - Ax[i]));
    if (fl) k.complementarity = std::max(k.complementarity, ym * std::abs(Ax[i] - p.l[i]));
    if (!fu) k.sign = std::max(k.sign, yp);
    if (!fl) k.sign = std::max(k.sign, ym);
  }
  return k;
}

QpSettings tight(vtvl::KktBackend b) {
  QpSettings s;
  s.eps_abs = 1e-10;
  s.kkt_backend = b;
  return s;
}

TEST(QpRandomOcp, SparseMatchesDenseAndSatisfiesKkt) {
  std::mt19937 gen(20240611);
  int solved = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Qp p = random_ocp(gen);
    QpSolver sparse, dense;
    sparse.setup(p.P, p.q, p.A, p.l, p.u, tight(vtvl::KktBackend::sparse_ldl));
    dense.setup(p.P, p.q, p.A, p.l, p.u, tight(vtvl::KktBackend::dense));
    const QpStatus ss = sparse.solve(), sd = dense.solve();
    ASSERT_EQ(ss, QpStatus::solved) << "trial " << trial << ": " << vtvl::to_string(ss);
    ASSERT_EQ(sd, QpStatus::solved) << "trial " << trial << ": " << vtvl::to_string(sd);
    ++solved;
    const VecX& x = sparse.solution().x;
    const VecX& y = sparse.solution().y;
    EXPECT_LE((x - dense.solution().x).lpNorm<Eigen::Infinity>(), 1e-8) << "trial " << trial;
    EXPECT_LE((y - dense.solution().y).lpNorm<Eigen::Infinity>(), 1e-8 * (1.0 + y.lpNorm<Eigen::Infinity>()))
        << "trial " << trial;
    const Kkt k = kkt_conditions(p, x, y);
    EXPECT_LE(k.stationarity, 1e-9) << "trial " << trial;
    EXPECT_LE(k.primal, 1e-9) << "trial " << trial;
    EXPECT_LE(k.complementarity, 1e-8) << "trial " << trial;
    EXPECT_LE(k.sign, 0.0) << "trial " << trial;
    EXPECT_LE(sparse.info().primal_residual, 1e-10);
    EXPECT_LE(sparse.info().dual_residual, 1e-10);
    EXPECT_LE(sparse.info().duality_gap, 1e-10);
    const double obj = 0.5 * x.dot(p.P * x) + p.q.dot(x);
    EXPECT_NEAR(sparse.info().objective, obj, 1e-9 * (1.0 + std::abs(obj)));
  }
  EXPECT_EQ(solved, 200);
}

TEST(QpSolver, EqualityOnlyQpIsOneNewtonStep) {
  // min 0.5|x|^2 s.t. x1 + x2 = 1 -> x = (0.5, 0.5), y = -0.5.
  const SparseMat P = from_triplets(2, 2, {{0, 0, 1.0}, {1, 1, 1.0}});
  const SparseMat A = from_triplets(1, 2, {{0, 0, 1.0}, {0, 1, 1.0}});
  VecX q = VecX::Zero(2), l(1), u(1);
  l << 1.0;
  u << 1.0;
  QpSolver s;
  s.setup(P, q, A, l, u);
  ASSERT_EQ(s.solve(), QpStatus::solved);
  EXPECT_NEAR(s.solution().x[0], 0.5, 1e-9);
  EXPECT_NEAR(s.solution().x[1], 0.5, 1e-9);
  EXPECT_NEAR(s.solution().y[0], -0.5, 1e-9);
  EXPECT_LE(s.info().iterations, 2);
}

TEST(QpSolver, UpperTriangleAndFullPGiveTheSameSolution) {
  std::mt19937 gen(3);
  const Qp p = random_ocp(gen);
  const SparseMat Pu = SparseMat(p.P.triangularView<Eigen::Upper>());
  QpSolver a, b;
  a.setup(p.P, p.q, p.A, p.l, p.u, tight(vtvl::KktBackend::sparse_ldl));
  b.setup(Pu, p.q, p.A, p.l, p.u, tight(vtvl::KktBackend::sparse_ldl));
  ASSERT_EQ(a.solve(), b.solve());
  EXPECT_LE((a.solution().x - b.solution().x).lpNorm<Eigen::Infinity>(), 1e-12);
}

TEST(QpSolver, UpdateValuesMatchesFreshSetup) {
  std::mt19937 gen(11);
  Qp p = random_ocp(gen);
  QpSolver warm;
  warm.setup(p.P, p.q, p.A, p.l, p.u, tight(vtvl::KktBackend::sparse_ldl));
  warm.solve();
  std::normal_distribution<double> g(0.0, 0.05);
  for (int k = 0; k < p.A.nonZeros(); ++k) p.A.valuePtr()[k] *= 1.0 + g(gen);
  for (int k = 0; k < p.P.nonZeros(); ++k) p.P.valuePtr()[k] *= 1.1;
  p.q *= 0.7;
  ASSERT_TRUE(warm.update_values(p.P, p.q, p.A, p.l, p.u));
  QpSolver fresh;
  fresh.setup(p.P, p.q, p.A, p.l, p.u, tight(vtvl::KktBackend::sparse_ldl));
  ASSERT_EQ(warm.solve(), fresh.solve());
  EXPECT_LE((warm.solution().x - fresh.solution().x).lpNorm<Eigen::Infinity>(), 1e-9);
  // Bad data is rejected without touching the pattern.
  VecX bad_l = p.l;
  bad_l[0] = p.u[0] + 1.0;
  EXPECT_FALSE(warm.update_values(nullptr, nullptr, nullptr, bad_l.data(), nullptr));
  EXPECT_EQ(warm.solve(), QpStatus::invalid_input);
}

TEST(QpSolver, DetectsPrimalInfeasibility) {
  // x1 >= 1 and x1 <= 0.
  const SparseMat P = from_triplets(2, 2, {{0, 0, 1.0}, {1, 1, 1.0}});
  const SparseMat A = from_triplets(2, 2, {{0, 0, 1.0}, {1, 0, 1.0}, {1, 1, 0.0}});
  VecX q = VecX::Ones(2), l(2), u(2);
  l << 1.0, -kInf;
  u << 1e20, 0.0;
  QpSolver s;
  s.setup(P, q, A, l, u);
  EXPECT_EQ(s.solve(), QpStatus::primal_infeasible);
  EXPECT_TRUE(s.solution().y.allFinite());
  // Certificate: A'y = 0, u'y+ - l'y- < 0.
  const VecX& y = s.solution().y;
  EXPECT_LE((A.transpose() * y).lpNorm<Eigen::Infinity>(), 1e-6);
  EXPECT_LT(u[1] * std::max(y[1], 0.0) + l[0] * std::min(y[0], 0.0), 0.0);
}

TEST(QpSolver, DetectsPrimalInfeasibleOcp) {
  std::mt19937 gen(5);
  Qp p = random_ocp(gen);
  // The first box row bounds x_0[0], which the first equality row fixes: contradict it.
  const int nx_rows = static_cast<int>(p.A.rows());
  int box0 = -1;
  for (int i = 0; i < nx_rows; ++i)
    if (p.l[i] != p.u[i]) {
      box0 = i;
      break;
    }
  ASSERT_GE(box0, 0);
  // Row box0 is c * x_0[0] with c > 0, and x_0[0] = u[0] is fixed.
  p.l[box0] = (p.u[0] + 2.0) * p.A.coeff(box0, 0);
  p.u[box0] = kInf;
  for (auto b : {vtvl::KktBackend::sparse_ldl, vtvl::KktBackend::dense}) {
    QpSolver s;
    QpSettings set;
    set.kkt_backend = b;
    s.setup(p.P, p.q, p.A, p.l, p.u, set);
    EXPECT_EQ(s.solve(), QpStatus::primal_infeasible) << vtvl::to_string(b);
    // The returned y is a Farkas certificate: A'y = 0, u'y+ - l'y- < 0.
    const VecX& y = s.solution().y;
    double support = 0.0;
    for (int i = 0; i < y.size(); ++i) {
      if (y[i] > 0.0) support += p.u[i] * y[i];
      if (y[i] < 0.0) support += p.l[i] * y[i];
    }
    EXPECT_LE((p.A.transpose() * y).lpNorm<Eigen::Infinity>(), 1e-6 * y.lpNorm<Eigen::Infinity>());
    EXPECT_LT(support, 0.0);
  }
}

TEST(QpSolver, DetectsDualInfeasibility) {
  // min x1^2 - x2 s.t. x2 >= 0: unbounded along x2.
  const SparseMat P = from_triplets(2, 2, {{0, 0, 2.0}});
  const SparseMat A = from_triplets(1, 2, {{0, 1, 1.0}});
  VecX q(2), l(1), u(1);
  q << 0.0, -1.0;
  l << 0.0;
  u << kInf;
  QpSolver s;
  s.setup(P, q, A, l, u);
  EXPECT_EQ(s.solve(), QpStatus::dual_infeasible);
  EXPECT_TRUE(s.solution().x.allFinite());
  EXPECT_GT(s.solution().x[1], 0.0);
  EXPECT_NEAR(s.solution().x[0], 0.0, 1e-6);

  // An unbounded LP: min -x1 - x2 s.t. x1 - x2 = 0, x >= 0.
  const SparseMat P0(2, 2);
  const SparseMat A2 = from_triplets(3, 2, {{0, 0, 1.0}, {0, 1, -1.0}, {1, 0, 1.0}, {2, 1, 1.0}});
  VecX q2(2), l2(3), u2(3);
  q2 << -1.0, -1.0;
  l2 << 0.0, 0.0, 0.0;
  u2 << 0.0, 1e20, 1e20;
  QpSolver s2;
  s2.setup(P0, q2, A2, l2, u2);
  EXPECT_EQ(s2.solve(), QpStatus::dual_infeasible);
}

TEST(QpSolver, SettingsValidationAndNames) {
  QpSettings s;
  EXPECT_NO_THROW(s.validate());
  s.eps_abs = -1.0;
  EXPECT_THROW(s.validate(), vtvl::InputError);
  s = QpSettings{};
  s.step_fraction = 1.0;
  EXPECT_THROW(s.validate(), vtvl::InputError);
  EXPECT_STREQ(vtvl::to_string(QpStatus::solved), "solved");
  EXPECT_STREQ(vtvl::to_string(QpStatus::primal_infeasible), "primal_infeasible");
  EXPECT_STREQ(vtvl::to_string(QpStatus::dual_infeasible), "dual_infeasible");
  EXPECT_STREQ(vtvl::to_string(vtvl::KktBackend::dense), "dense");
  QpSolver unset;
  EXPECT_EQ(unset.solve(), QpStatus::invalid_input);
  // Inconsistent sizes are rejected by setup.
  const SparseMat P = from_triplets(2, 2, {{0, 0, 1.0}});
  const SparseMat A = from_triplets(1, 3, {{0, 0, 1.0}});
  VecX q = VecX::Zero(2), l = VecX::Zero(1), u = VecX::Ones(1);
  EXPECT_THROW(unset.setup(P, q, A, l, u), vtvl::InputError);
}

// Warm start (solve_warm) from the solution of a nearby QP: the same solution
// as a fresh solve of the perturbed QP (dense oracle), in fewer iterations
// overall; a useless guess still gives the solution (fresh-start fallback).
TEST(QpSolver, WarmStartMatchesFreshSolveOfThePerturbedQp) {
  std::mt19937 gen(77);
  std::normal_distribution<double> g(0.0, 1.0);
  int warm_its = 0, fresh_its = 0, warm_kept = 0;
  for (int trial = 0; trial < 50; ++trial) {
    Qp p = random_ocp(gen);
    QpSolver warm, dense;
    warm.setup(p.P, p.q, p.A, p.l, p.u, tight(vtvl::KktBackend::sparse_ldl));
    ASSERT_EQ(warm.solve(), QpStatus::solved);
    const VecX x0 = warm.solution().x, y0 = warm.solution().y;
    for (int j = 0; j < p.q.size(); ++j) p.q[j] += 0.01 * g(gen);
    ASSERT_TRUE(warm.update_values(p.P, p.q, p.A, p.l, p.u));
    dense.setup(p.P, p.q, p.A, p.l, p.u, tight(vtvl::KktBackend::dense));
    ASSERT_EQ(dense.solve(), QpStatus::solved);
    ASSERT_EQ(warm.solve_warm(x0.data(), y0.data(), 1e-4), QpStatus::solved) << "trial " << trial;
    warm_its += warm.info().iterations;
    warm_kept += warm.info().warm_started ? 1 : 0;
    EXPECT_LE((warm.solution().x - dense.solution().x).lpNorm<Eigen::Infinity>(), 1e-8) << "trial " << trial;
    EXPECT_LE((warm.solution().y - dense.solution().y).lpNorm<Eigen::Infinity>(),
              1e-8 * (1.0 + dense.solution().y.lpNorm<Eigen::Infinity>()))
        << "trial " << trial;
    EXPECT_LE(warm.info().primal_residual, 1e-10);
    EXPECT_LE(warm.info().dual_residual, 1e-10);
    EXPECT_LE(warm.info().duality_gap, 1e-10);
    ASSERT_EQ(warm.solve(), QpStatus::solved);
    fresh_its += warm.info().iterations;
    EXPECT_FALSE(warm.info().warm_started);
    // A useless guess: huge multipliers of the wrong sign, primal far off.
    const VecX xb = VecX::Constant(x0.size(), 1e3), yb = -1e6 * y0.cwiseSign() - VecX::Constant(y0.size(), 1e6);
    ASSERT_EQ(warm.solve_warm(xb.data(), yb.data(), 1e-4), QpStatus::solved) << "trial " << trial;
    EXPECT_LE((warm.solution().x - dense.solution().x).lpNorm<Eigen::Infinity>(), 1e-8) << "trial " << trial;
  }
  std::printf("QP warm start: %d of 50 kept, %d iterations (fresh %d)\n", warm_kept, warm_its, fresh_its);
  EXPECT_GE(warm_kept, 40);
  EXPECT_LT(warm_its, fresh_its);
}

TEST(QpSolver, SolveAndUpdateDoNotAllocate) {
  SuiteSparse_config.malloc_func = ss_malloc;
  SuiteSparse_config.calloc_func = ss_calloc;
  SuiteSparse_config.realloc_func = ss_realloc;
  SuiteSparse_config.free_func = ss_free;
  std::mt19937 gen(99);
  Qp p = random_ocp(gen);
  QpSolver s;
  g_allocs = 0;
  g_counting = true;
  s.setup(p.P, p.q, p.A, p.l, p.u);
  g_counting = false;
  EXPECT_GT(g_allocs.load(), 0);  // the counter works: setup allocates
  for (int rep = 0; rep < 3; ++rep) {
    p.q *= 0.9;
    g_allocs = 0;
    g_counting = true;
    const bool ok = s.update_values(p.P, p.q, p.A, p.l, p.u);
    const QpStatus st = s.solve();
    const VecX& x0 = s.solution().x;
    const QpStatus sw = s.solve_warm(x0.data(), s.solution().y.data(), 1e-4);  // the guess aliases the solution
    g_counting = false;
    EXPECT_EQ(sw, QpStatus::solved);
    EXPECT_TRUE(ok);
    EXPECT_EQ(st, QpStatus::solved);
    EXPECT_EQ(g_allocs.load(), 0) << "rep " << rep;
  }
}

}  // namespace
