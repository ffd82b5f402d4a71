// The C shim over vtvl::Nmpc: every C++ exception is caught and turned into a code.
#include <exception>
#include <memory>
#include <new>
#include <string>

#include "vtvl/errors.hpp"
#include "vtvl/nmpc.hpp"
#include "vtvl/vtvl.h"

struct vtvl_nmpc_workspace {
  vtvl::Nmpc nmpc;                // the controller
  bool has_reference = false;     // a scenario was given
};

namespace {

thread_local std::string g_last_error;

vtvl_error fail(vtvl_error code, const char* what) {
  try {
    g_last_error = what ? what : "";
  } catch (...) {
  }
  return code;
}

void fill_info(const vtvl::NmpcInfo& in, vtvl_nmpc_info* out) {
  if (!out) return;
  out->status = static_cast<vtvl_nmpc_status>(static_cast<int>(in.status));
  out->command_source = static_cast<vtvl_nmpc_command_source>(static_cast<int>(in.command_source));
  out->sqp_iterations = in.sqp_iterations;
  out->qp_iterations = in.qp_iterations;
  out->kkt_residual = in.kkt_residual;
  out->cost = in.cost;
  out->slack = in.slack;
  out->solve_time_s = in.solve_time_s;
  out->preparation_time_s = in.preparation_time_s;
  out->feedback_time_s = in.feedback_time_s;
}

}  // namespace

extern "C" {

void vtvl_nmpc_default_settings(vtvl_nmpc_settings* s) {
  if (!s) return;
  s->method = VTVL_NMPC_METHOD_FROM_FILE;
  s->max_sqp_iterations = 0;
  s->tolerance = 0;
  s->max_solve_time_s = -1;
  s->rk4_substeps = 0;
  s->velocity_reference_zero = 0;
  s->qp_formulation = VTVL_NMPC_QP_FROM_FILE;
}

vtvl_error vtvl_nmpc_setup(const char* vehicle_json, const char* controller_json, const char* scenario_json,
                           const vtvl_nmpc_settings* settings, vtvl_nmpc_workspace** handle) {
  if (!handle) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  *handle = nullptr;
  if (!vehicle_json || !controller_json) return fail(VTVL_ERROR_NULL_ARGUMENT, "vehicle_json or controller_json is NULL");
  try {
    const vtvl::VehicleParams vehicle = vtvl::parse_vehicle_json(vehicle_json, "<vehicle>");
    const vtvl::ControllerParams controller = vtvl::parse_controller_json(controller_json, "<controller>");
    vtvl::NmpcSettings s = vtvl::nmpc_settings(controller.nmpc);
    vtvl_nmpc_settings d;
    vtvl_nmpc_default_settings(&d);
    const vtvl_nmpc_settings& o = settings ? *settings : d;
    if (o.method == VTVL_NMPC_METHOD_SQP) s.method = vtvl::NmpcMethod::sqp;
    else if (o.method == VTVL_NMPC_METHOD_RTI) s.method = vtvl::NmpcMethod::rti;
    else if (o.method != VTVL_NMPC_METHOD_FROM_FILE) return fail(VTVL_ERROR_INVALID_INPUT, "settings.method: unknown value");
    if (o.max_sqp_iterations > 0) s.max_sqp_iterations = o.max_sqp_iterations;
    if (o.tolerance > 0) s.tolerance = o.tolerance;
    if (o.max_solve_time_s >= 0) s.max_solve_time_s = o.max_solve_time_s;
    if (o.rk4_substeps > 0) s.rk4_substeps = o.rk4_substeps;
    if (o.velocity_reference_zero) s.velocity_reference = vtvl::NmpcVelocityReference::zero;
    if (o.qp_formulation == VTVL_NMPC_QP_CONDENSED) s.qp_formulation = vtvl::NmpcQpFormulation::condensed;
    else if (o.qp_formulation == VTVL_NMPC_QP_SPARSE) s.qp_formulation = vtvl::NmpcQpFormulation::sparse;
    else if (o.qp_formulation != VTVL_NMPC_QP_FROM_FILE)
      return fail(VTVL_ERROR_INVALID_INPUT, "settings.qp_formulation: unknown value");
    auto ws = std::make_unique<vtvl_nmpc_workspace>();
    if (scenario_json) {
      const vtvl::ScenarioParams scenario = vtvl::parse_scenario_json(scenario_json, "<scenario>");
      ws->nmpc.setup(vehicle, s, &scenario.reference);
      ws->has_reference = true;
    } else {
      ws->nmpc.setup(vehicle, s, nullptr);
    }
    *handle = ws.release();
    g_last_error.clear();
    return VTVL_OK;
  } catch (const vtvl::InputError& e) {
    return fail(VTVL_ERROR_INVALID_INPUT, e.what());
  } catch (const std::bad_alloc&) {
    return fail(VTVL_ERROR_OUT_OF_MEMORY, "out of memory");
  } catch (const std::exception& e) {
    return fail(VTVL_ERROR_INTERNAL, e.what());
  } catch (...) {
    return fail(VTVL_ERROR_INTERNAL, "unknown exception");
  }
}

vtvl_error vtvl_nmpc_step(vtvl_nmpc_workspace* handle, double t_s, const double x0[VTVL_NX],
                          const double u_prev[VTVL_NU], double mass_kg, double u_out[VTVL_NU], vtvl_nmpc_info* info) {
  if (!handle || !x0 || !u_prev || !u_out) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle, x0, u_prev or u_out is NULL");
  if (!handle->nmpc.is_setup()) return fail(VTVL_ERROR_NOT_SETUP, "handle not set up");
  if (!handle->has_reference) return fail(VTVL_ERROR_NO_REFERENCE, "no scenario given to vtvl_nmpc_setup");
  try {
    const vtvl::State x = Eigen::Map<const vtvl::State>(x0);
    const vtvl::Input up = Eigen::Map<const vtvl::Input>(u_prev);
    vtvl::Input u;
    handle->nmpc.step(t_s, x, up, mass_kg, u);
    for (int i = 0; i < VTVL_NU; ++i) u_out[i] = u(i);
    fill_info(handle->nmpc.info(), info);
    return VTVL_OK;
  } catch (const std::exception& e) {
    return fail(VTVL_ERROR_INTERNAL, e.what());
  } catch (...) {
    return fail(VTVL_ERROR_INTERNAL, "unknown exception");
  }
}

vtvl_error vtvl_nmpc_cleanup(vtvl_nmpc_workspace* handle) {
  delete handle;
  return VTVL_OK;
}

const char* vtvl_error_string(vtvl_error code) {
  switch (code) {
    case VTVL_OK: return "ok";
    case VTVL_ERROR_NULL_ARGUMENT: return "null argument";
    case VTVL_ERROR_INVALID_INPUT: return "invalid input";
    case VTVL_ERROR_NOT_SETUP: return "not set up";
    case VTVL_ERROR_NO_REFERENCE: return "no scenario reference";
    case VTVL_ERROR_OUT_OF_MEMORY: return "out of memory";
    case VTVL_ERROR_INTERNAL: return "internal error";
  }
  return "unknown error code";
}

const char* vtvl_nmpc_status_string(vtvl_nmpc_status status) {
  if (status < VTVL_NMPC_SOLVED || status > VTVL_NMPC_NOT_SETUP) return "unknown";
  return vtvl::to_string(static_cast<vtvl::NmpcStatus>(static_cast<int>(status)));
}

const char* vtvl_last_error_message(void) { return g_last_error.c_str(); }

}  // extern "C"
