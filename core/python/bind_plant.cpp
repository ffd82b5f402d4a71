// Bindings for the plant area (filled in by its module).
#include "bindings.hpp"

namespace vtvl_py {
void bind_plant(nanobind::module_&) {}
}  // namespace vtvl_py
