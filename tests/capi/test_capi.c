/* The C API as a flight team uses it, in C99 (run_c_test.sh compiles it with
 * -std=c99 -pedantic-errors against the installed library through pkg-config):
 * ten seconds of the prediction model (vtvl_model_step) flown by the flight
 * software handle (vtvl_fsw), every command checked bit for bit against the
 * same loop in C++ (the file vtvl_capi_reference wrote); plus the version,
 * the capabilities and the settings-size guard.
 *   test_capi <dir with vehicle.json, controller.json, scenario.json> <reference file>
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <vtvl/vtvl.h>

#include "flight_loop.h"

static char* read_file(const char* dir, const char* name) {
  char path[4096];
  FILE* f;
  long n;
  char* text;
  sprintf(path, "%.4000s/%s", dir, name);
  f = fopen(path, "rb");
  if (!f) {
    fprintf(stderr, "cannot read %s\n", path);
    exit(2);
  }
  fseek(f, 0, SEEK_END);
  n = ftell(f);
  fseek(f, 0, SEEK_SET);
  text = (char*)malloc((size_t)n + 1);
  if (!text || fread(text, 1, (size_t)n, f) != (size_t)n) exit(2);
  text[n] = 0;
  fclose(f);
  return text;
}

#define CHECK(call)                                                                           \
  do {                                                                                        \
    vtvl_error e_ = (call);                                                                   \
    if (e_ != VTVL_OK) {                                                                      \
      fprintf(stderr, "%s: %s (%s)\n", #call, vtvl_error_string(e_), vtvl_last_error_message()); \
      exit(1);                                                                                \
    }                                                                                         \
  } while (0)

static long g_compared = 0;

/* The next reference line against u, bit for bit. */
static void compare(FILE* ref, const double u[VTVL_NU], const char* what, int step) {
  char line[512];
  char* p;
  int i;
  if (!fgets(line, sizeof line, ref)) {
    fprintf(stderr, "reference ends before %s of step %d\n", what, step);
    exit(1);
  }
  p = line;
  for (i = 0; i < VTVL_NU; ++i) {
    const double want = strtod(p, &p);
    if (memcmp(&want, &u[i], sizeof want) != 0) {
      fprintf(stderr, "step %d, %s, input %d: C %a, C++ %a\n", step, what, i, u[i], want);
      exit(1);
    }
  }
  ++g_compared;
}

int main(int argc, char** argv) {
  char *vehicle, *controller, *scenario, version[32];
  vtvl_model_workspace* model = NULL;
  vtvl_fsw_workspace* fsw = NULL;
  vtvl_fsw_settings settings;
  vtvl_fsw_output out;
  vtvl_sensor_sample samples[6];
  double x[VTVL_NX], xn[VTVL_NX], u0[VTVL_NU], u[VTVL_NU], mass;
  int k, i, engine_on, flew_nmpc = 0;
  FILE* ref;
  if (argc != 3) {
    fprintf(stderr, "usage: test_capi <files dir> <reference file>\n");
    return 2;
  }
  vehicle = read_file(argv[1], "vehicle.json");
  controller = read_file(argv[1], "controller.json");
  scenario = read_file(argv[1], "scenario.json");

  /* The library is the one the header describes, and holds the flight software. */
  sprintf(version, "%d.%d.%d", VTVL_VERSION_MAJOR, VTVL_VERSION_MINOR, VTVL_VERSION_PATCH);
  if (strcmp(version, vtvl_version()) != 0) {
    fprintf(stderr, "header %s, library %s\n", version, vtvl_version());
    return 1;
  }
  if ((vtvl_capabilities() & (VTVL_CAP_FSW | VTVL_CAP_MODEL | VTVL_CAP_EKF)) != (VTVL_CAP_FSW | VTVL_CAP_MODEL | VTVL_CAP_EKF)) {
    fprintf(stderr, "capabilities 0x%x lack the flight software\n", vtvl_capabilities());
    return 1;
  }

  CHECK(vtvl_fsw_settings_from_file(controller, scenario, &settings));
  /* A settings struct of another layout is refused, naming the field. */
  settings.size -= 1;
  if (vtvl_fsw_setup(vehicle, controller, scenario, &settings, &fsw) != VTVL_ERROR_SETTINGS_SIZE || fsw != NULL ||
      strstr(vtvl_last_error_message(), "size") == NULL) {
    fprintf(stderr, "a settings struct of the wrong size was not refused\n");
    return 1;
  }
  settings.size += 1;
  settings.max_solve_time_s = 0; /* the wall-time cap off: the deterministic closed loop */
  CHECK(vtvl_fsw_setup(vehicle, controller, scenario, &settings, &fsw));
  CHECK(vtvl_model_setup(vehicle, controller, &model));
  /* The flight software refuses a step before its reset. */
  if (vtvl_fsw_step(fsw, 0.0, 0.01, &out) != VTVL_ERROR_NOT_SETUP) {
    fprintf(stderr, "a step before reset was not refused\n");
    return 1;
  }

  CHECK(vtvl_model_initial_mass(model, &mass));
  CHECK(vtvl_model_hover(model, mass, x, u0));
  CHECK(vtvl_fsw_reset(fsw, x, u0));
  ref = fopen(argv[2], "r");
  if (!ref) {
    fprintf(stderr, "cannot read %s\n", argv[2]);
    return 2;
  }
  for (k = 0; k < FLIGHT_STEPS; ++k) {
    const double t_k = k * (FLIGHT_TICKS_PER_STEP * FLIGHT_IMU_DT);
    CHECK(vtvl_fsw_step(fsw, t_k, t_k + FLIGHT_DELAY, &out));
    compare(ref, out.u_motor, "motor command", k);
    if (out.nmpc_stepped && (out.nmpc.status == VTVL_NMPC_SOLVED || out.nmpc.status == VTVL_NMPC_MAX_ITERATIONS))
      ++flew_nmpc;
    for (i = 0; i < FLIGHT_TICKS_PER_STEP; ++i) {
      const int j = FLIGHT_TICKS_PER_STEP * k + i;
      int n;
      CHECK(vtvl_fsw_actuators(fsw, j * FLIGHT_IMU_DT, u, &engine_on));
      compare(ref, u, "actuator command", k);
      CHECK(vtvl_model_step(model, FLIGHT_IMU_DT, x, u, mass, xn));
      n = flight_samples(j + 1, x, xn, samples);
      CHECK(vtvl_fsw_sensors(fsw, (j + 1) * FLIGHT_IMU_DT, samples, n));
      memcpy(x, xn, sizeof x);
    }
  }
  {
    char extra[8];
    if (fgets(extra, sizeof extra, ref)) {
      fprintf(stderr, "the C++ reference has more commands than the C loop\n");
      return 1;
    }
  }
  fclose(ref);
  printf("C99 program: %ld commands identical to the C++ loop; %d NMPC steps converged; at 10 s height %.3f m, phase %s\n",
         g_compared, flew_nmpc, -x[9], vtvl_mission_phase_string(out.phase));
  /* Not vacuous: the vehicle took off under the NMPC and follows the plan's 1 m hover. */
  if (flew_nmpc < FLIGHT_STEPS / 2 || -x[9] < 0.5 || out.phase < VTVL_PHASE_FLIGHT) {
    fprintf(stderr, "the flight did not take off as planned\n");
    return 1;
  }
  CHECK(vtvl_fsw_cleanup(fsw));
  CHECK(vtvl_model_cleanup(model));
  CHECK(vtvl_fsw_cleanup(NULL));
  free(vehicle);
  free(controller);
  free(scenario);
  return 0;
}
