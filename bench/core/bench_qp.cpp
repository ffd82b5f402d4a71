// Benchmark of the QP solver on a random QP of the NMPC's shape: 21 states x
// 9 stages plus 4 inputs per stage (246 variables at N = 9), dynamics as equality rows, box bounds.
// Reports the solve time (median over repetitions); never asserts.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "vtvl/qp.hpp"

namespace {

struct OcpQp {
  vtvl::SparseMat P, A;
  vtvl::VecX q, l, u;
};

// x_{k+1} = A_k x_k + B_k u_k, k = 0..N-1, x_0 fixed; diagonal stage costs;
// boxes around a simulated trajectory (feasible by construction) with a
// linear cost pulling against them, so a share of the bounds is active.
OcpQp make_ocp(int nx, int nu, int N, unsigned seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> un(0.1, 1.0);
  const int nz = (N + 1) * nx + N * nu;
  const int neq = (N + 1) * nx;
  const int m = neq + nz;
  auto xi = [&](int k) { return k * nx; };
  auto ui = [&](int k) { return (N + 1) * nx + k * nu; };
  std::vector<Eigen::Triplet<double>> pt, at;
  for (int k = 0; k <= N; ++k)
    for (int i = 0; i < nx; ++i) pt.emplace_back(xi(k) + i, xi(k) + i, un(gen));
  for (int k = 0; k < N; ++k)
    for (int i = 0; i < nu; ++i) pt.emplace_back(ui(k) + i, ui(k) + i, un(gen));
  vtvl::VecX z(nz);
  for (int i = 0; i < nx; ++i) {
    z[i] = 0.5 * g(gen);
    at.emplace_back(i, xi(0) + i, 1.0);
  }
  for (int k = 0; k < N; ++k) {
    for (int j = 0; j < nu; ++j) z[ui(k) + j] = 0.5 * g(gen);
    for (int i = 0; i < nx; ++i) {
      const int row = (k + 1) * nx + i;
      double next = 0.0;
      at.emplace_back(row, xi(k + 1) + i, -1.0);
      for (int j = 0; j < nx; ++j) {
        if (j != i && (j - i + nx) % nx >= 3) continue;
        const double a = (j == i ? 1.0 : 0.0) + 0.1 * g(gen);
        at.emplace_back(row, xi(k) + j, a);
        next += a * z[xi(k) + j];
      }
      for (int j = 0; j < nu; ++j) {
        if ((i + j) % 3 != 0) continue;
        const double b = 0.2 * g(gen);
        at.emplace_back(row, ui(k) + j, b);
        next += b * z[ui(k) + j];
      }
      z[xi(k + 1) + i] = next;
    }
  }
  for (int j = 0; j < nz; ++j) at.emplace_back(neq + j, j, 1.0);
  OcpQp p;
  p.P.resize(nz, nz);
  p.P.setFromTriplets(pt.begin(), pt.end());
  p.A.resize(m, nz);
  p.A.setFromTriplets(at.begin(), at.end());
  p.P.makeCompressed();
  p.A.makeCompressed();
  p.q = vtvl::VecX::NullaryExpr(nz, [&]() { return 2.0 * g(gen); });
  p.l.resize(m);
  p.u.resize(m);
  for (int i = 0; i < nx; ++i) p.l[i] = p.u[i] = z[i];
  for (int i = nx; i < neq; ++i) p.l[i] = p.u[i] = 0.0;
  for (int j = 0; j < nz; ++j) {
    p.l[neq + j] = z[j] - 0.5 * un(gen);
    p.u[neq + j] = z[j] + 0.5 * un(gen);
  }
  return p;
}

void BM_QpSolveOcp(benchmark::State& state) {
  const int nx = 21, nu = 4, N = static_cast<int>(state.range(0));
  const OcpQp p = make_ocp(nx, nu, N, 7);
  vtvl::QpSolver solver;
  vtvl::QpSettings s;
  s.eps_abs = 1e-6;
  s.refine_steps = static_cast<int>(state.range(1));
  solver.setup(p.P, p.q, p.A, p.l, p.u, s);
  int iters = 0;
  for (auto _ : state) {
    solver.update_values(p.P, p.q, p.A, p.l, p.u);
    benchmark::DoNotOptimize(solver.solve());
    iters = solver.info().iterations;
  }
  state.counters["n"] = static_cast<double>(p.P.cols());
  state.counters["m"] = static_cast<double>(p.A.rows());
  state.counters["ipm_iter"] = iters;
  state.counters["kkt_dim"] = static_cast<double>(p.P.cols() + p.A.rows());
  state.counters["solved"] = solver.info().status == vtvl::QpStatus::solved ? 1.0 : 0.0;
}
// Args: horizon N, iterative-refinement steps.
BENCHMARK(BM_QpSolveOcp)->Args({9, 4})->Args({9, 1})->Args({20, 4})->Unit(benchmark::kMicrosecond)->Repetitions(5)->ReportAggregatesOnly(true);

void BM_QpSetupOcp(benchmark::State& state) {
  const OcpQp p = make_ocp(21, 4, 9, 7);
  for (auto _ : state) {
    vtvl::QpSolver solver;
    solver.setup(p.P, p.q, p.A, p.l, p.u);
    benchmark::DoNotOptimize(solver.num_variables());
  }
}
BENCHMARK(BM_QpSetupOcp)->Unit(benchmark::kMicrosecond);

}  // namespace

