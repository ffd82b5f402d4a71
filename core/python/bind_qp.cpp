// Bindings for the qp area (filled in by its module).
#include "bindings.hpp"

namespace vtvl_py {
void bind_qp(nanobind::module_&) {}
}  // namespace vtvl_py
