/* vtvl_fsw_lcm: the flight software as a process, for software in the loop.
 *
 * Runs the C API's flight-software handle (vtvl/vtvl.h, vtvl_fsw_*) on the
 * vehicle's LCM messages (schemas/lcm/sil/): it subscribes to the sensors and
 * the plant's clock, and publishes its telemetry and the actuator commands.
 * At the three rates of the handle, as the in-process closed loop calls them
 * (core/src/sim/closed_loop.cpp through vtvl/flight_software_link.hpp):
 *
 *   init_t      vtvl_fsw_reset, then the control instant t = 0;
 *   samples     buffered as they arrive (imu_t, attitude_t, ...);
 *   tick_t(t)   vtvl_fsw_sensors(t, the buffered samples); the telemetry
 *               vtvl_fsw_status_get(t); at a control instant (t reached
 *               k * period) vtvl_fsw_step(k * period, t_apply); then
 *               vtvl_fsw_actuators(t): fsw_status_t and command_t of the tick.
 *
 * t_apply is k * period + the compute delay in lock-step (the plant waits for
 * every command), k * period in real time (the command applies as it
 * arrives). Exit: 0 when the plant says the flight is over, 2 on bad
 * arguments or files, 3 on an error of the handle or a lost sample, 4 when
 * the plant is silent for --idle-timeout seconds.
 *
 *   vtvl_fsw_lcm --lcm URL --vehicle V.json --controller C.json --scenario S.json
 *                [--method sqp|rti] [--flight-test 0|1] [--max-solve-time S] [--idle-timeout S]
 */
#include <errno.h>
#include <lcm/lcm.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <vtvl/vtvl.h>

#include "vtvl_sil_altimeter_t.h"
#include "vtvl_sil_attitude_t.h"
#include "vtvl_sil_command_t.h"
#include "vtvl_sil_fsw_status_t.h"
#include "vtvl_sil_gimbal_encoder_t.h"
#include "vtvl_sil_imu_t.h"
#include "vtvl_sil_init_t.h"
#include "vtvl_sil_leg_switches_t.h"
#include "vtvl_sil_load_cell_t.h"
#include "vtvl_sil_position_t.h"
#include "vtvl_sil_tick_t.h"

typedef struct fsw_process {
  lcm_t* lcm;
  vtvl_fsw_workspace* fsw;
  int64_t session; /* the flight answered; 0 before init */
  int initialised;
  int lockstep;
  double period_s, delay_s;
  int n_steps, k; /* control instants of the flight; the next one */
  int64_t last_seq;
  vtvl_sensor_sample* samples;
  int n_samples, capacity;
  vtvl_sil_fsw_status_t status; /* the last reply, re-sent when the plant asks again */
  vtvl_sil_command_t command;
  double event_t[VTVL_FSW_MAX_EVENTS];
  int8_t event_phase[VTVL_FSW_MAX_EVENTS];
  int done, failed;
  double last_heard;
} fsw_process;

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int api_failed(fsw_process* p, vtvl_error e, const char* call) {
  if (e == VTVL_OK) return 0;
  fprintf(stderr, "vtvl_fsw_lcm: %s: %s: %s\n", call, vtvl_error_string(e), vtvl_last_error_message());
  p->failed = 1;
  return 1;
}

static char* read_file(const char* path) {
  FILE* f = fopen(path, "rb");
  if (!f) {
    fprintf(stderr, "vtvl_fsw_lcm: %s: %s\n", path, strerror(errno));
    return NULL;
  }
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  char* text = malloc((size_t)n + 1);
  if (!text || fread(text, 1, (size_t)n, f) != (size_t)n) {
    fprintf(stderr, "vtvl_fsw_lcm: %s: cannot read\n", path);
    fclose(f);
    free(text);
    return NULL;
  }
  text[n] = '\0';
  fclose(f);
  return text;
}

static void add_sample(fsw_process* p, int64_t session, double t, vtvl_sensor_kind kind, const double* v, int n) {
  if (!p->initialised || session != p->session) return;
  if (p->n_samples == p->capacity) {
    p->capacity = p->capacity ? 2 * p->capacity : 256;
    p->samples = realloc(p->samples, (size_t)p->capacity * sizeof(vtvl_sensor_sample));
    if (!p->samples) {
      fprintf(stderr, "vtvl_fsw_lcm: out of memory\n");
      exit(3);
    }
  }
  vtvl_sensor_sample* s = &p->samples[p->n_samples++];
  memset(s, 0, sizeof(*s));
  s->t_s = t;
  s->kind = kind;
  for (int i = 0; i < n; ++i) s->v[i] = v[i];
  p->last_heard = now_s();
}

static void on_imu(const lcm_recv_buf_t* rb, const char* ch, const vtvl_sil_imu_t* m, void* u) {
  (void)rb, (void)ch;
  double v[6] = {m->gyro_rad_s[0], m->gyro_rad_s[1], m->gyro_rad_s[2], m->accel_m_s2[0], m->accel_m_s2[1], m->accel_m_s2[2]};
  add_sample(u, m->session, m->t_s, VTVL_SENSOR_IMU, v, 6);
}
static void on_attitude(const lcm_recv_buf_t* rb, const char* ch, const vtvl_sil_attitude_t* m, void* u) {
  (void)rb, (void)ch;
  add_sample(u, m->session, m->t_s, VTVL_SENSOR_ATTITUDE, m->q_body_to_ned, 4);
}
static void on_position(const lcm_recv_buf_t* rb, const char* ch, const vtvl_sil_position_t* m, void* u) {
  (void)rb, (void)ch;
  double v[6] = {m->position_ned_m[0], m->position_ned_m[1], m->position_ned_m[2],
                 m->velocity_ned_m_s[0], m->velocity_ned_m_s[1], m->velocity_ned_m_s[2]};
  add_sample(u, m->session, m->t_s, VTVL_SENSOR_POSITION, v, 6);
}
static void on_encoder(const lcm_recv_buf_t* rb, const char* ch, const vtvl_sil_gimbal_encoder_t* m, void* u) {
  (void)rb, (void)ch;
  add_sample(u, m->session, m->t_s, VTVL_SENSOR_ENCODER, m->gimbal_rad, 3);
}
static void on_load_cell(const lcm_recv_buf_t* rb, const char* ch, const vtvl_sil_load_cell_t* m, void* u) {
  (void)rb, (void)ch;
  add_sample(u, m->session, m->t_s, VTVL_SENSOR_LOAD_CELL, &m->thrust_N, 1);
}
static void on_altimeter(const lcm_recv_buf_t* rb, const char* ch, const vtvl_sil_altimeter_t* m, void* u) {
  (void)rb, (void)ch;
  double v[2] = {m->height_m, m->valid};
  add_sample(u, m->session, m->t_s, VTVL_SENSOR_ALTIMETER, v, 2);
}
static void on_legs(const lcm_recv_buf_t* rb, const char* ch, const vtvl_sil_leg_switches_t* m, void* u) {
  (void)rb, (void)ch;
  double v[2] = {m->any_closed ? 1.0 : 0.0, (double)m->closed_mask};
  add_sample(u, m->session, m->t_s, VTVL_SENSOR_LEG_CONTACT, v, 2);
}

static void publish_reply(fsw_process* p) {
  vtvl_sil_fsw_status_t_publish(p->lcm, "VTVL_SIL_STATUS", &p->status);
  vtvl_sil_command_t_publish(p->lcm, "VTVL_SIL_COMMAND", &p->command);
}

/* The telemetry at t, a control instant if one is due, the command to hold from t. */
static void answer(fsw_process* p, int64_t seq, double t) {
  vtvl_fsw_status st;
  if (api_failed(p, vtvl_fsw_status_get(p->fsw, t, &st), "vtvl_fsw_status_get")) return;
  vtvl_sil_fsw_status_t* s = &p->status;
  memset(s, 0, sizeof(*s));
  s->session = p->session;
  s->seq = seq;
  s->t_s = st.t_s;
  memcpy(s->x_est, st.x_est, sizeof(s->x_est));
  s->mass_kg = st.mass_kg;
  memcpy(s->u_applied, st.u_applied, sizeof(s->u_applied));
  s->throttle_applied = st.throttle_applied;
  memcpy(s->u_pending, st.u_pending, sizeof(s->u_pending));
  memcpy(s->plan_position_ned_m, st.plan_position_ned_m, sizeof(s->plan_position_ned_m));
  memcpy(s->plan_target_ned_m, st.plan_target_ned_m, sizeof(s->plan_target_ned_m));
  s->flight_test = (int8_t)st.flight_test;
  s->phase = (int8_t)st.phase;
  s->engine_on = (int8_t)st.engine_on;
  s->touchdown_detected_s = st.touchdown_detected_s;
  s->n_events = st.n_events < VTVL_FSW_MAX_EVENTS ? st.n_events : VTVL_FSW_MAX_EVENTS;
  for (int i = 0; i < s->n_events; ++i) {
    p->event_t[i] = st.event_t_s[i];
    p->event_phase[i] = (int8_t)st.event_phase[i];
  }
  s->event_t_s = p->event_t;
  s->event_phase = p->event_phase;
  s->abort_reason = (char*)st.abort_reason;
  s->control_seq = -1;
  /* The control instant k * period, once the plant's clock reached it (the closed loop's test). */
  if (p->k < p->n_steps && t >= (double)p->k * p->period_s - 1e-12) {
    const double t_k = (double)p->k * p->period_s;
    const double t_apply = p->lockstep ? t_k + fmin(0.999 * p->period_s, p->delay_s) : t_k;
    vtvl_fsw_output out;
    if (api_failed(p, vtvl_fsw_step(p->fsw, t_k, t_apply, &out), "vtvl_fsw_step")) return;
    vtvl_fsw_status after;
    if (api_failed(p, vtvl_fsw_status_get(p->fsw, t, &after), "vtvl_fsw_status_get")) return;
    s->control_seq = p->k;
    s->control_t_s = t_k;
    s->nmpc_stepped = (int8_t)out.nmpc_stepped;
    s->qp_iterations = out.nmpc.qp_iterations;
    s->sqp_iterations = out.nmpc.sqp_iterations;
    s->optimized = (int8_t)(out.nmpc.status == VTVL_NMPC_SOLVED || out.nmpc.status == VTVL_NMPC_MAX_ITERATIONS ||
                            out.nmpc.status == VTVL_NMPC_TIME_LIMIT || out.nmpc.status == VTVL_NMPC_RTI_STEP);
    s->controller_time_s = after.controller_time_s;
    s->non_finite = (int8_t)after.command_non_finite;
    memcpy(s->u_controller, out.u_controller, sizeof(s->u_controller));
    ++p->k;
  }
  double u[VTVL_NU];
  int engine_on = 1;
  if (api_failed(p, vtvl_fsw_actuators(p->fsw, t, u, &engine_on), "vtvl_fsw_actuators")) return;
  vtvl_sil_command_t* c = &p->command;
  memset(c, 0, sizeof(*c));
  c->session = p->session;
  c->seq = seq;
  c->t_s = t;
  for (int i = 0; i < 3; ++i) c->gimbal_rad[i] = u[i];
  c->throttle = u[3];
  c->engine_on = (int8_t)engine_on;
  c->control_seq = p->k - 1;
  publish_reply(p);
}

static void on_init(const lcm_recv_buf_t* rb, const char* ch, const vtvl_sil_init_t* m, void* user) {
  (void)rb, (void)ch;
  fsw_process* p = user;
  p->last_heard = now_s();
  if (p->initialised) {
    if (m->session == p->session && p->last_seq == 0) publish_reply(p); /* the plant missed the answer */
    return;
  }
  p->session = m->session;
  p->initialised = 1;
  p->lockstep = m->lockstep;
  p->period_s = m->control_period_s;
  p->delay_s = m->compute_delay_s;
  p->n_steps = m->n_control_steps;
  p->k = 0;
  p->last_seq = 0;
  p->n_samples = 0;
  if (api_failed(p, vtvl_fsw_reset(p->fsw, m->x0, m->u0), "vtvl_fsw_reset")) return;
  answer(p, 0, 0.0);
}

static void on_tick(const lcm_recv_buf_t* rb, const char* ch, const vtvl_sil_tick_t* m, void* user) {
  (void)rb, (void)ch;
  fsw_process* p = user;
  if (!p->initialised || m->session != p->session) return;
  p->last_heard = now_s();
  if (m->done) {
    p->done = 1;
    return;
  }
  if (m->seq <= p->last_seq) return;
  if (m->seq != p->last_seq + 1 || m->n_samples != p->n_samples) {
    fprintf(stderr, "vtvl_fsw_lcm: tick %lld at t = %.6f s: %d samples announced, %d received (tick %lld expected)\n",
            (long long)m->seq, m->t_s, m->n_samples, p->n_samples, (long long)(p->last_seq + 1));
    p->failed = 1;
    return;
  }
  p->last_seq = m->seq;
  if (api_failed(p, vtvl_fsw_sensors(p->fsw, m->t_s, p->samples, p->n_samples), "vtvl_fsw_sensors")) return;
  p->n_samples = 0;
  answer(p, m->seq, m->t_s);
}

static int usage(const char* why) {
  fprintf(stderr, "vtvl_fsw_lcm: %s\nusage: vtvl_fsw_lcm --lcm URL --vehicle V.json --controller C.json "
                  "--scenario S.json [--method sqp|rti] [--flight-test 0|1] [--max-solve-time S] [--idle-timeout S]\n",
          why);
  return 2;
}

int main(int argc, char** argv) {
  const char *url = NULL, *vehicle = NULL, *controller = NULL, *scenario = NULL, *method = NULL;
  int flight_test = -1;
  double max_solve = 0, idle_timeout = 10;
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    if (i + 1 >= argc) return usage("every option takes a value");
    const char* v = argv[++i];
    if (!strcmp(a, "--lcm")) url = v;
    else if (!strcmp(a, "--vehicle")) vehicle = v;
    else if (!strcmp(a, "--controller")) controller = v;
    else if (!strcmp(a, "--scenario")) scenario = v;
    else if (!strcmp(a, "--method")) method = v;
    else if (!strcmp(a, "--flight-test")) flight_test = atoi(v);
    else if (!strcmp(a, "--max-solve-time")) max_solve = atof(v);
    else if (!strcmp(a, "--idle-timeout")) idle_timeout = atof(v);
    else return usage(a);
  }
  if (!url || !vehicle || !controller || !scenario) return usage("--lcm, --vehicle, --controller and --scenario are required");
  if (method && strcmp(method, "sqp") && strcmp(method, "rti")) return usage("--method: sqp or rti");
  char* vtext = read_file(vehicle);
  char* ctext = read_file(controller);
  char* stext = read_file(scenario);
  if (!vtext || !ctext || !stext) return 2;

  static fsw_process p;
  vtvl_fsw_settings settings;
  if (vtvl_fsw_settings_from_file(ctext, stext, &settings) != VTVL_OK) {
    fprintf(stderr, "vtvl_fsw_lcm: %s / %s: %s\n", controller, scenario, vtvl_last_error_message());
    return 2;
  }
  settings.max_solve_time_s = max_solve;
  if (method) settings.nmpc_method = strcmp(method, "rti") ? VTVL_NMPC_METHOD_SQP : VTVL_NMPC_METHOD_RTI;
  if (flight_test >= 0) settings.flight_test = flight_test;
  if (vtvl_fsw_setup(vtext, ctext, stext, &settings, &p.fsw) != VTVL_OK) {
    fprintf(stderr, "vtvl_fsw_lcm: setup: %s\n", vtvl_last_error_message());
    return 2;
  }
  p.lcm = lcm_create(url);
  if (!p.lcm) {
    fprintf(stderr, "vtvl_fsw_lcm: LCM: cannot open %s\n", url);
    return 2;
  }
  vtvl_sil_init_t_subscribe(p.lcm, "VTVL_SIL_INIT", on_init, &p);
  vtvl_sil_tick_t_subscribe(p.lcm, "VTVL_SIL_TICK", on_tick, &p);
  vtvl_sil_imu_t_subscribe(p.lcm, "VTVL_SIL_IMU", on_imu, &p);
  vtvl_sil_attitude_t_subscribe(p.lcm, "VTVL_SIL_ATTITUDE", on_attitude, &p);
  vtvl_sil_position_t_subscribe(p.lcm, "VTVL_SIL_POSVEL", on_position, &p);
  vtvl_sil_gimbal_encoder_t_subscribe(p.lcm, "VTVL_SIL_ENCODER", on_encoder, &p);
  vtvl_sil_load_cell_t_subscribe(p.lcm, "VTVL_SIL_LOAD_CELL", on_load_cell, &p);
  vtvl_sil_altimeter_t_subscribe(p.lcm, "VTVL_SIL_ALTIMETER", on_altimeter, &p);
  vtvl_sil_leg_switches_t_subscribe(p.lcm, "VTVL_SIL_LEGS", on_legs, &p);
  fprintf(stderr, "vtvl_fsw_lcm: ready on %s\n", url);
  p.last_heard = now_s();
  int rc = 0;
  while (!p.done && !p.failed) {
    lcm_handle_timeout(p.lcm, 100);
    if (p.initialised && now_s() - p.last_heard > idle_timeout) {
      fprintf(stderr, "vtvl_fsw_lcm: the plant has been silent for %.1f s\n", idle_timeout);
      rc = 4;
      break;
    }
  }
  if (p.failed) rc = 3;
  vtvl_fsw_cleanup(p.fsw);
  lcm_destroy(p.lcm);
  free(p.samples);
  free(vtext);
  free(ctext);
  free(stext);
  return rc;
}
