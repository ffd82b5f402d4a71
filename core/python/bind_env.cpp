// Bindings for the env area (filled in by its module).
#include "bindings.hpp"

namespace vtvl_py {
void bind_env(nanobind::module_&) {}
}  // namespace vtvl_py
