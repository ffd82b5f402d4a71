// The C shim over vtvl::Nmpc (vtvl.h, NMPC section).
#include <memory>

#include "capi/capi_common.hpp"
#include "vtvl/nmpc.hpp"

using vtvl::capi::fail;
using vtvl::capi::guarded;

struct vtvl_nmpc_workspace {
  vtvl::Nmpc nmpc;             // the controller
  bool has_reference = false;  // a scenario was given
};

namespace {

static_assert(VTVL_NMPC_METHOD_SQP == static_cast<int>(vtvl::NmpcMethod::sqp));
static_assert(VTVL_NMPC_METHOD_RTI == static_cast<int>(vtvl::NmpcMethod::rti));
static_assert(VTVL_NMPC_QP_CONDENSED == static_cast<int>(vtvl::NmpcQpFormulation::condensed));
static_assert(VTVL_NMPC_QP_SPARSE == static_cast<int>(vtvl::NmpcQpFormulation::sparse));
static_assert(VTVL_NMPC_SOLVED == static_cast<int>(vtvl::NmpcStatus::solved));
static_assert(VTVL_NMPC_MAX_ITERATIONS == static_cast<int>(vtvl::NmpcStatus::max_iterations));
static_assert(VTVL_NMPC_TIME_LIMIT == static_cast<int>(vtvl::NmpcStatus::time_limit));
static_assert(VTVL_NMPC_RTI_STEP == static_cast<int>(vtvl::NmpcStatus::rti_step));
static_assert(VTVL_NMPC_QP_FAILED == static_cast<int>(vtvl::NmpcStatus::qp_failed));
static_assert(VTVL_NMPC_INVALID_INPUT == static_cast<int>(vtvl::NmpcStatus::invalid_input));
static_assert(VTVL_NMPC_NOT_SETUP == static_cast<int>(vtvl::NmpcStatus::not_setup));
static_assert(VTVL_NMPC_COMMAND_OPTIMIZED == static_cast<int>(vtvl::NmpcCommandSource::optimized));
static_assert(VTVL_NMPC_COMMAND_SHIFTED_PLAN == static_cast<int>(vtvl::NmpcCommandSource::shifted_plan));
static_assert(VTVL_NMPC_COMMAND_HOVER_TRIM == static_cast<int>(vtvl::NmpcCommandSource::hover_trim));
static_assert(VTVL_NX == vtvl::kNx && VTVL_NU == vtvl::kNu);

void fill_settings(const vtvl::NmpcSettings& n, vtvl_nmpc_settings* s) {
  s->size = sizeof(vtvl_nmpc_settings);
  s->method = static_cast<vtvl_nmpc_method>(static_cast<int>(n.method));
  s->qp_formulation = static_cast<vtvl_nmpc_qp_formulation>(static_cast<int>(n.qp_formulation));
  s->max_sqp_iterations = n.max_sqp_iterations;
  s->tolerance = n.tolerance;
  s->max_solve_time_s = n.max_solve_time_s;
  s->rk4_substeps = n.rk4_substeps;
  s->warm_start = n.warm_start ? 1 : 0;
  s->velocity_reference_zero = n.velocity_reference == vtvl::NmpcVelocityReference::zero ? 1 : 0;
}

}  // namespace

namespace vtvl::capi {

// The C settings onto C++ ones (the rest from the controller file); throws InputError naming the field.
void apply_nmpc_settings(const vtvl_nmpc_settings& o, NmpcSettings& s) {
  const int method = enum_value(o.method), formulation = enum_value(o.qp_formulation);
  if (method != VTVL_NMPC_METHOD_SQP && method != VTVL_NMPC_METHOD_RTI)
    throw InputError("<vtvl_nmpc_settings>", "method", "unknown value");
  if (formulation != VTVL_NMPC_QP_CONDENSED && formulation != VTVL_NMPC_QP_SPARSE)
    throw InputError("<vtvl_nmpc_settings>", "qp_formulation", "unknown value");
  s.method = static_cast<NmpcMethod>(method);
  s.qp_formulation = static_cast<NmpcQpFormulation>(formulation);
  s.max_sqp_iterations = o.max_sqp_iterations;
  s.tolerance = o.tolerance;
  s.max_solve_time_s = o.max_solve_time_s;
  s.rk4_substeps = o.rk4_substeps;
  s.warm_start = o.warm_start != 0;
  s.velocity_reference = o.velocity_reference_zero ? NmpcVelocityReference::zero : NmpcVelocityReference::reference;
}

void fill_nmpc_info(const NmpcInfo& in, vtvl_nmpc_info* out) {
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

}  // namespace vtvl::capi

extern "C" {

void vtvl_nmpc_default_settings(vtvl_nmpc_settings* s) {
  if (s) fill_settings(vtvl::NmpcSettings{}, s);
}

vtvl_error vtvl_nmpc_settings_from_file(const char* controller_json, vtvl_nmpc_settings* s) {
  if (!controller_json || !s) return fail(VTVL_ERROR_NULL_ARGUMENT, "controller_json or settings is NULL");
  return guarded([&] {
    fill_settings(vtvl::nmpc_settings(vtvl::parse_controller_json(controller_json, "<controller>").nmpc), s);
    return VTVL_OK;
  });
}

vtvl_error vtvl_nmpc_setup(const char* vehicle_json, const char* controller_json, const char* scenario_json,
                           const vtvl_nmpc_settings* settings, vtvl_nmpc_workspace** handle) {
  if (!handle) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  *handle = nullptr;
  if (!vehicle_json || !controller_json) return fail(VTVL_ERROR_NULL_ARGUMENT, "vehicle_json or controller_json is NULL");
  if (settings && !vtvl::capi::settings_size_ok(settings))
    return fail(VTVL_ERROR_SETTINGS_SIZE, "settings->size: fill the settings with vtvl_nmpc_settings_from_file");
  return guarded([&] {
    const vtvl::VehicleParams vehicle = vtvl::parse_vehicle_json(vehicle_json, "<vehicle>");
    const vtvl::ControllerParams controller = vtvl::parse_controller_json(controller_json, "<controller>");
    vtvl::NmpcSettings s = vtvl::nmpc_settings(controller.nmpc);
    if (settings) vtvl::capi::apply_nmpc_settings(*settings, s);
    auto ws = std::make_unique<vtvl_nmpc_workspace>();
    if (scenario_json) {
      const vtvl::ScenarioParams scenario = vtvl::parse_scenario_json(scenario_json, "<scenario>");
      ws->nmpc.setup(vehicle, s, &scenario.reference);
      ws->has_reference = true;
    } else {
      ws->nmpc.setup(vehicle, s, nullptr);
    }
    *handle = ws.release();
    vtvl::capi::clear_error();
    return VTVL_OK;
  });
}

vtvl_error vtvl_nmpc_step(vtvl_nmpc_workspace* h, double t_s, const double x0[VTVL_NX], const double u_prev[VTVL_NU],
                          double mass_kg, double u_out[VTVL_NU], vtvl_nmpc_info* info) {
  if (!h || !x0 || !u_prev || !u_out) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle, x0, u_prev or u_out is NULL");
  if (!h->nmpc.is_setup()) return fail(VTVL_ERROR_NOT_SETUP, "handle not set up");
  if (!h->has_reference) return fail(VTVL_ERROR_NO_REFERENCE, "no scenario given to vtvl_nmpc_setup");
  return guarded([&] {
    vtvl::Input u;
    h->nmpc.step(t_s, vtvl::capi::to_state(x0), vtvl::capi::to_input(u_prev), mass_kg, u);
    vtvl::capi::copy_out(u, u_out);
    vtvl::capi::fill_nmpc_info(h->nmpc.info(), info);
    return VTVL_OK;
  });
}

vtvl_error vtvl_nmpc_prepare(vtvl_nmpc_workspace* h, double t_s, double mass_kg) {
  if (!h) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  if (!h->nmpc.is_setup()) return fail(VTVL_ERROR_NOT_SETUP, "handle not set up");
  if (!h->has_reference) return fail(VTVL_ERROR_NO_REFERENCE, "no scenario given to vtvl_nmpc_setup");
  return guarded([&] {
    h->nmpc.prepare(t_s, mass_kg);
    return VTVL_OK;
  });
}

vtvl_error vtvl_nmpc_feedback(vtvl_nmpc_workspace* h, const double x0[VTVL_NX], const double u_prev[VTVL_NU],
                              double u_out[VTVL_NU], vtvl_nmpc_info* info) {
  if (!h || !x0 || !u_prev || !u_out) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle, x0, u_prev or u_out is NULL");
  if (!h->nmpc.is_setup()) return fail(VTVL_ERROR_NOT_SETUP, "handle not set up");
  return guarded([&] {
    vtvl::Input u;
    h->nmpc.feedback(vtvl::capi::to_state(x0), vtvl::capi::to_input(u_prev), u);
    vtvl::capi::copy_out(u, u_out);
    vtvl::capi::fill_nmpc_info(h->nmpc.info(), info);
    return VTVL_OK;
  });
}

vtvl_error vtvl_nmpc_reset(vtvl_nmpc_workspace* h) {
  if (!h) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  return guarded([&] {
    h->nmpc.reset();
    return VTVL_OK;
  });
}

vtvl_error vtvl_nmpc_set_disturbance(vtvl_nmpc_workspace* h, const double force_ned_N[3], const double moment_body_Nm[3]) {
  if (!h || !force_ned_N || !moment_body_Nm) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle, force or moment is NULL");
  return guarded([&] {
    h->nmpc.set_disturbance(vtvl::capi::to_vec3(force_ned_N), vtvl::capi::to_vec3(moment_body_Nm));
    return VTVL_OK;
  });
}

vtvl_error vtvl_nmpc_set_play(vtvl_nmpc_workspace* h, const double play_rad[3]) {
  if (!h || !play_rad) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle or play_rad is NULL");
  return guarded([&] {
    h->nmpc.set_play(vtvl::capi::to_vec3(play_rad));
    return VTVL_OK;
  });
}

vtvl_error vtvl_nmpc_dims_get(const vtvl_nmpc_workspace* h, vtvl_nmpc_dims* d) {
  if (!h || !d) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle or dims is NULL");
  if (!h->nmpc.is_setup()) return fail(VTVL_ERROR_NOT_SETUP, "handle not set up");
  const vtvl::NmpcDims& n = h->nmpc.dims();
  d->nx = n.nx;
  d->nu = n.nu;
  d->ny = n.ny;
  d->horizon = n.horizon;
  d->blocks = n.blocks;
  d->num_variables = n.num_variables;
  d->num_constraints = n.num_constraints;
  return VTVL_OK;
}

vtvl_error vtvl_nmpc_plan(const vtvl_nmpc_workspace* h, double* x, double* u) {
  if (!h) return fail(VTVL_ERROR_NULL_ARGUMENT, "handle is NULL");
  if (!h->nmpc.is_setup()) return fail(VTVL_ERROR_NOT_SETUP, "handle not set up");
  const vtvl::NmpcSolution& s = h->nmpc.solution();
  if (x) Eigen::Map<vtvl::MatX>(x, s.x.rows(), s.x.cols()) = s.x;
  if (u) Eigen::Map<vtvl::MatX>(u, s.u.rows(), s.u.cols()) = s.u;
  return VTVL_OK;
}

vtvl_error vtvl_nmpc_cleanup(vtvl_nmpc_workspace* h) {
  delete h;
  return VTVL_OK;
}

const char* vtvl_nmpc_status_string(vtvl_nmpc_status status) {
  const int s = vtvl::capi::enum_value(status);
  if (s < VTVL_NMPC_SOLVED || s > VTVL_NMPC_NOT_SETUP) return "unknown";
  return vtvl::to_string(static_cast<vtvl::NmpcStatus>(s));
}

}  // extern "C"
