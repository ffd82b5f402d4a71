// Bindings for the qp area: _core.qp_solve over CSC arrays (see vtvl/qp.py).
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>

#include <string>

#include "bindings.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/qp.hpp"

namespace nb = nanobind;

namespace vtvl_py {

namespace {
using IArr = nb::ndarray<const int, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using DArr = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using DOut = nb::ndarray<nb::numpy, double, nb::ndim<1>>;

vtvl::CscView view(int rows, int cols, const IArr& indptr, const IArr& indices, const DArr& data, const char* name) {
  if (static_cast<int>(indptr.shape(0)) != cols + 1)
    throw vtvl::InputError("", std::string("qp_solve.") + name, "indptr must have cols + 1 entries");
  const int nnz = indptr.data()[cols];
  if (static_cast<int>(indices.shape(0)) < nnz || static_cast<int>(data.shape(0)) < nnz)
    throw vtvl::InputError("", std::string("qp_solve.") + name, "indices/data shorter than indptr[-1]");
  vtvl::CscView v;
  v.rows = rows;
  v.cols = cols;
  v.col_ptr = indptr.data();
  v.row_ind = indices.data();
  v.values = data.data();
  return v;
}

DOut to_numpy(const vtvl::VecX& v) {
  double* buf = new double[v.size() > 0 ? v.size() : 1];
  for (Eigen::Index k = 0; k < v.size(); ++k) buf[k] = v[k];
  nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  return DOut(buf, {static_cast<size_t>(v.size())}, owner);
}
}  // namespace

void bind_qp(nb::module_& m) {
  m.def(
      "qp_solve",
      [](int n, IArr P_indptr, IArr P_indices, DArr P_data, DArr q, int m_rows, IArr A_indptr, IArr A_indices,
         DArr A_data, DArr l, DArr u, double eps, int max_iter, const std::string& kkt, double eps_rel,
         int refine_steps, int scaling_iter, bool verbose) {
        vtvl::QpSettings s;
        s.eps_abs = eps;
        s.eps_rel = eps_rel;
        s.max_iter = max_iter;
        s.refine_steps = refine_steps;
        s.scaling_iter = scaling_iter;
        s.verbose = verbose;
        if (kkt == "sparse" || kkt == "sparse_ldl")
          s.kkt_backend = vtvl::KktBackend::sparse_ldl;
        else if (kkt == "dense")
          s.kkt_backend = vtvl::KktBackend::dense;
        else
          throw vtvl::InputError("", "qp_solve.kkt", "must be 'sparse' or 'dense'");
        if (static_cast<int>(q.shape(0)) != n || static_cast<int>(l.shape(0)) != m_rows ||
            static_cast<int>(u.shape(0)) != m_rows)
          throw vtvl::InputError("", "qp_solve", "q, l, u sizes do not match n, m");
        const vtvl::CscView P = view(n, n, P_indptr, P_indices, P_data, "P");
        const vtvl::CscView A = view(m_rows, n, A_indptr, A_indices, A_data, "A");
        vtvl::QpSolver solver;
        {
          nb::gil_scoped_release release;
          solver.setup(P, q.data(), A, l.data(), u.data(), s);
          solver.solve();
        }
        const vtvl::QpInfo& info = solver.info();
        nb::dict out;
        out["x"] = to_numpy(solver.solution().x);
        out["y"] = to_numpy(solver.solution().y);
        out["status"] = std::string(vtvl::to_string(info.status));
        out["iterations"] = info.iterations;
        out["primal_residual"] = info.primal_residual;
        out["dual_residual"] = info.dual_residual;
        out["duality_gap"] = info.duality_gap;
        out["objective"] = info.objective;
        return out;
      },
      nb::arg("n"), nb::arg("P_indptr"), nb::arg("P_indices"), nb::arg("P_data"), nb::arg("q"), nb::arg("m"),
      nb::arg("A_indptr"), nb::arg("A_indices"), nb::arg("A_data"), nb::arg("l"), nb::arg("u"),
      nb::arg("eps") = 1e-6, nb::arg("max_iter") = 200, nb::arg("kkt") = "sparse", nb::arg("eps_rel") = 0.0,
      nb::arg("refine_steps") = 4, nb::arg("scaling_iter") = 15, nb::arg("verbose") = false,
      "Solve min 0.5x'Px + q'x s.t. l <= Ax <= u from CSC arrays (int32 indptr/indices, float64 data; P upper "
      "triangle). Returns a dict x, y, status, iterations, primal_residual, dual_residual, duality_gap, objective.");
}

}  // namespace vtvl_py
