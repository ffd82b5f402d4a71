// vtvl._core: the C++ core made importable from Python.
#include <nanobind/nanobind.h>

#include "bindings.hpp"
#include "vtvl/errors.hpp"

namespace nb = nanobind;

NB_MODULE(_core, m) {
  m.doc() = "vtvl core: vehicle model, plant, EKF, NMPC and QP solver (C++17)";
  m.attr("__version__") = VTVL_VERSION;
  m.attr("git_commit") = VTVL_GIT_COMMIT;
  nb::exception<vtvl::InputError>(m, "InputError", PyExc_ValueError);
  vtvl_py::bind_model(m);
  vtvl_py::bind_qp(m);
  vtvl_py::bind_env(m);
  vtvl_py::bind_nmpc(m);
  vtvl_py::bind_plant(m);
  vtvl_py::bind_sim(m);
  vtvl_py::bind_ekf(m);
  vtvl_py::bind_sil(m);
}
