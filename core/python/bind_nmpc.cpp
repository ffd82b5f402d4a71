// Bindings for the nmpc area (filled in by its module).
#include "bindings.hpp"

namespace vtvl_py {
void bind_nmpc(nanobind::module_&) {}
}  // namespace vtvl_py
