// What every C shim file shares: the thread's last error message, the guard
// that turns every C++ exception into a code, the JSON parsing of the files,
// and the conversions of the C structs that mirror C++ ones.
#pragma once
#include <cstddef>
#include <cstring>
#include <exception>
#include <new>
#include <string>
#include <type_traits>
#include <vector>

#include "vtvl/errors.hpp"
#include "vtvl/plant.hpp"
#include "vtvl/types.hpp"
#include "vtvl/vtvl.h"

namespace vtvl {
struct NmpcInfo;
struct NmpcSettings;
}  // namespace vtvl

namespace vtvl::capi {

// The NMPC section's conversions (capi_nmpc.cpp), shared with vtvl_fsw.
void fill_nmpc_info(const NmpcInfo& in, vtvl_nmpc_info* out);
void apply_nmpc_settings(const vtvl_nmpc_settings& o, NmpcSettings& s);  // throws InputError naming the field

// Sets the thread's last error message and returns the code (never throws).
vtvl_error fail(vtvl_error code, const char* what) noexcept;
void clear_error() noexcept;
const char* last_error() noexcept;

// Runs f (returning vtvl_error) with every exception turned into a code and a message.
template <class F>
vtvl_error guarded(F&& f) noexcept {
  try {
    return f();
  } catch (const InputError& e) {
    return fail(VTVL_ERROR_INVALID_INPUT, e.what());
  } catch (const std::bad_alloc&) {
    return fail(VTVL_ERROR_OUT_OF_MEMORY, "out of memory");
  } catch (const std::exception& e) {
    return fail(VTVL_ERROR_INTERNAL, e.what());
  } catch (...) {
    return fail(VTVL_ERROR_INTERNAL, "unknown exception");
  }
}

// The int a C caller stored in an enum field, read without loading it as the
// C++ enum (a value outside the enumerators would be undefined behaviour there).
template <class E>
int enum_value(const E& e) {
  static_assert(std::is_enum_v<E> && sizeof(E) == sizeof(int));
  int v;
  std::memcpy(&v, &e, sizeof v);
  return v;
}

// A settings struct of this library's layout (filled by its own call).
template <class S>
bool settings_size_ok(const S* s) {
  return s->size == sizeof(S);
}

inline State to_state(const double* x) { return Eigen::Map<const State>(x); }
inline Input to_input(const double* u) { return Eigen::Map<const Input>(u); }
inline Vec3 to_vec3(const double* v) { return Eigen::Map<const Vec3>(v); }
template <class V>
void copy_out(const V& v, double* out) {
  for (int i = 0; i < v.size(); ++i) out[i] = v(i);
}

// vtvl_sensor_sample mirrors vtvl::SensorSample field for field.
static_assert(std::is_standard_layout_v<vtvl_sensor_sample> && std::is_standard_layout_v<SensorSample>);
static_assert(sizeof(vtvl_sensor_sample) == sizeof(SensorSample));
static_assert(offsetof(vtvl_sensor_sample, t_s) == offsetof(SensorSample, t_s));
static_assert(offsetof(vtvl_sensor_sample, kind) == offsetof(SensorSample, kind));
static_assert(offsetof(vtvl_sensor_sample, v) == offsetof(SensorSample, v));
static_assert(sizeof(vtvl_sensor_kind) == sizeof(SensorKind));
static_assert(VTVL_SENSOR_IMU == static_cast<int>(SensorKind::imu));
static_assert(VTVL_SENSOR_ATTITUDE == static_cast<int>(SensorKind::attitude));
static_assert(VTVL_SENSOR_POSITION == static_cast<int>(SensorKind::position));
static_assert(VTVL_SENSOR_ENCODER == static_cast<int>(SensorKind::encoder));
static_assert(VTVL_SENSOR_LOAD_CELL == static_cast<int>(SensorKind::load_cell));
static_assert(VTVL_SENSOR_ALTIMETER == static_cast<int>(SensorKind::altimeter));
static_assert(VTVL_SENSOR_LEG_CONTACT == static_cast<int>(SensorKind::leg_contact));
static_assert(kSensorKinds == 7);

// Copies n C samples into `out` (cleared; capacity kept: allocates nothing within it).
// An error (and the thread's message) when n is negative, a kind unknown or n beyond the capacity.
vtvl_error copy_samples(const vtvl_sensor_sample* in, int n, std::vector<SensorSample>& out, bool append = false) noexcept;

}  // namespace vtvl::capi
