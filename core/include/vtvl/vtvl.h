/* vtvl C API: the flight software of the vehicle (paper section 3) for
 * onboard use - the NMPC, the EKF, the disturbance observer, the backlash
 * inverse, the mission manager, and vtvl_fsw composing them as the closed
 * loop does - plus the NMPC's prediction model. C99; see docs/c_api.md.
 *
 * Every component follows one lifecycle (OSQP style):
 *   vtvl_X_settings_from_file / vtvl_X_default_settings  fill the settings
 *   vtvl_X_setup    the only call that allocates; returns the handle
 *   vtvl_X_reset / step / ...   allocate nothing (counted in the tests)
 *   vtvl_X_cleanup  frees (NULL accepted)
 * Every function returns a vtvl_error for misuse (null pointers, bad files,
 * a step before setup, a settings struct of another size); the solver's own
 * outcome is info->status. No C++ exception crosses this interface; the
 * detail of the last error of the calling thread is vtvl_last_error_message().
 * Settings structs start with `size` (set by the filling calls to their
 * sizeof): setup refuses a struct of another layout. A NMPC step never
 * writes NaN: on any failure u_out is the shifted previous plan or hover trim,
 * clipped to the bounds.
 *
 * Files are passed as JSON texts (vehicle, controller, scenario: the formats
 * of jobs/paper/ and schemas/). Units SI, angles in radians. State x (21):
 * quaternion body->NED (w,x,y,z), body rates, NED position, NED velocity,
 * gimbal angles, gimbal rates, throttle state and its rate. Input u (4):
 * gimbal commands x, y, z and throttle ratio. Matrices column-major.
 */
#ifndef VTVL_H
#define VTVL_H

#include <stddef.h>

#if defined(_WIN32)
#define VTVL_API __declspec(dllexport)
#else
#define VTVL_API __attribute__((visibility("default")))
#endif

#ifdef __cplusplus
extern "C" {
#endif

#define VTVL_VERSION_MAJOR 0
#define VTVL_VERSION_MINOR 1
#define VTVL_VERSION_PATCH 0

#define VTVL_NX 21 /* model states */
#define VTVL_NU 4  /* inputs */

/* ---- common ---------------------------------------------------------------------------- */

/* Misuse and setup errors, apart from the solvers' status. */
typedef enum vtvl_error {
  VTVL_OK = 0,                  /* success */
  VTVL_ERROR_NULL_ARGUMENT = 1, /* a required pointer was NULL */
  VTVL_ERROR_INVALID_INPUT = 2, /* a file, a setting or an argument was rejected (see vtvl_last_error_message) */
  VTVL_ERROR_NOT_SETUP = 3,     /* the handle was not set up (or, vtvl_fsw, not reset) */
  VTVL_ERROR_NO_REFERENCE = 4,  /* step needs a scenario, none was given to setup */
  VTVL_ERROR_OUT_OF_MEMORY = 5, /* allocation failed in setup */
  VTVL_ERROR_INTERNAL = 6,      /* an unexpected exception (see vtvl_last_error_message) */
  VTVL_ERROR_SETTINGS_SIZE = 7, /* settings->size is not this library's sizeof: fill it by the library's call */
  VTVL_ERROR_CAPACITY = 8       /* more samples than the buffer set up holds (settings sample_capacity) */
} vtvl_error;

/* "0.1.0": the library's version (compare with VTVL_VERSION_* of the header compiled against). */
VTVL_API const char* vtvl_version(void);

/* What this build contains: a bit mask of vtvl_capability. */
typedef enum vtvl_capability {
  VTVL_CAP_NMPC_SQP = 1 << 0,         /* NMPC, SQP to convergence */
  VTVL_CAP_NMPC_RTI = 1 << 1,         /* NMPC, real-time iteration (prepare / feedback) */
  VTVL_CAP_NMPC_SPARSE_QP = 1 << 2,   /* the uncondensed QP formulation */
  VTVL_CAP_NMPC_PLAY = 1 << 3,        /* the backlash in the NMPC's prediction (II-naive) */
  VTVL_CAP_EKF = 1 << 4,              /* the EKF */
  VTVL_CAP_OBSERVER = 1 << 5,         /* the disturbance observer */
  VTVL_CAP_BACKLASH_INVERSE = 1 << 6, /* the backlash inverse */
  VTVL_CAP_MISSION = 1 << 7,          /* the flight plan and mission manager */
  VTVL_CAP_FSW = 1 << 8,              /* the composed flight software */
  VTVL_CAP_MODEL = 1 << 9             /* the prediction model */
} vtvl_capability;
VTVL_API unsigned vtvl_capabilities(void);

VTVL_API const char* vtvl_error_string(vtvl_error code);
/* Detail of the last error of this thread ("" after a success of a setup). */
VTVL_API const char* vtvl_last_error_message(void);

/* A sensor sample (mirrors vtvl::SensorSample). */
typedef enum vtvl_sensor_kind {
  VTVL_SENSOR_IMU = 0,         /* v[0..2] gyro [rad/s] (body, inertial), v[3..5] accelerometer specific force [m/s^2] */
  VTVL_SENSOR_ATTITUDE = 1,    /* v[0..3] quaternion body->NED w, x, y, z */
  VTVL_SENSOR_POSITION = 2,    /* v[0..2] NED position [m], v[3..5] NED velocity [m/s] */
  VTVL_SENSOR_ENCODER = 3,     /* v[0..2] gimbal angles [rad] */
  VTVL_SENSOR_LOAD_CELL = 4,   /* v[0] thrust of engine 0 [N] */
  VTVL_SENSOR_ALTIMETER = 5,   /* v[0] height above ground [m], v[1] valid 1 / below range -1 / no reading 0 */
  VTVL_SENSOR_LEG_CONTACT = 6  /* v[0] any switch closed (0/1), v[1] bit mask of closed switches */
} vtvl_sensor_kind;

typedef struct vtvl_sensor_sample {
  double t_s;            /* sample instant [s] */
  vtvl_sensor_kind kind; /* which sensor */
  double v[7];           /* values, by kind (above) */
} vtvl_sensor_sample;

/* ---- NMPC ------------------------------------------------------------------------------ */

/* Outcome of a step (mirrors vtvl::NmpcStatus). */
typedef enum vtvl_nmpc_status {
  VTVL_NMPC_SOLVED = 0,         /* converged: KKT residual <= tolerance */
  VTVL_NMPC_MAX_ITERATIONS = 1, /* SQP iteration cap; last iterate applied */
  VTVL_NMPC_TIME_LIMIT = 2,     /* wall-time cap; last iterate applied */
  VTVL_NMPC_RTI_STEP = 3,       /* RTI: one QP solved, full step applied */
  VTVL_NMPC_QP_FAILED = 4,      /* QP failed: fallback command */
  VTVL_NMPC_INVALID_INPUT = 5,  /* non-finite x0, u_prev, mass or time: fallback command */
  VTVL_NMPC_NOT_SETUP = 6       /* no setup */
} vtvl_nmpc_status;

/* Where the command of a step came from (mirrors vtvl::NmpcCommandSource). */
typedef enum vtvl_nmpc_command_source {
  VTVL_NMPC_COMMAND_OPTIMIZED = 0,    /* u_0 of this step's solution */
  VTVL_NMPC_COMMAND_SHIFTED_PLAN = 1, /* fallback: the previous plan shifted by one sample */
  VTVL_NMPC_COMMAND_HOVER_TRIM = 2    /* fallback: zero gimbal, hover throttle */
} vtvl_nmpc_command_source;

/* Mirrors vtvl::NmpcMethod. */
typedef enum vtvl_nmpc_method {
  VTVL_NMPC_METHOD_SQP = 0, /* SQP to convergence */
  VTVL_NMPC_METHOD_RTI = 1  /* real-time iteration */
} vtvl_nmpc_method;

/* Mirrors vtvl::NmpcQpFormulation. */
typedef enum vtvl_nmpc_qp_formulation {
  VTVL_NMPC_QP_CONDENSED = 0, /* states eliminated: a small dense-structured KKT (the default) */
  VTVL_NMPC_QP_SPARSE = 1     /* the multiple-shooting QP over states and inputs */
} vtvl_nmpc_qp_formulation;

/* The solver settings; every field is used as it stands (no "from the file" values). */
typedef struct vtvl_nmpc_settings {
  size_t size;                             /* sizeof(vtvl_nmpc_settings), set by the filling calls */
  vtvl_nmpc_method method;                 /* SQP or RTI */
  vtvl_nmpc_qp_formulation qp_formulation; /* condensed or sparse QP */
  int max_sqp_iterations;                  /* SQP iteration cap per step, >= 1 */
  double tolerance;                        /* KKT tolerance (inf-norm), > 0 */
  double max_solve_time_s;                 /* wall-time cap per step, checked between SQP iterations [s]; 0 = no cap */
  int rk4_substeps;                        /* RK4 substeps per sample, >= 1 */
  int warm_start;                          /* 1: shift the last plan; 0: every step from hover trim */
  int velocity_reference_zero;             /* 1: v_r = 0; 0: v_r = d p_r / dt */
} vtvl_nmpc_settings;

/* Table 1's settings (no file). */
VTVL_API void vtvl_nmpc_default_settings(vtvl_nmpc_settings* settings);
/* The settings of a controller file's nmpc block (method, QP formulation, iteration cap, tolerance,
 * substeps, warm start; the wall-time cap 0.05 s, which the file does not set). */
VTVL_API vtvl_error vtvl_nmpc_settings_from_file(const char* controller_json, vtvl_nmpc_settings* settings);

/* Statistics of a step. */
typedef struct vtvl_nmpc_info {
  vtvl_nmpc_status status;                 /* outcome */
  vtvl_nmpc_command_source command_source; /* origin of u_out */
  int sqp_iterations;                      /* QPs solved this step */
  int qp_iterations;                       /* interior-point iterations, summed */
  double kkt_residual;                     /* NLP KKT residual (inf-norm) */
  double cost;                             /* OCP objective */
  double slack;                            /* eps of the soft output bounds */
  double solve_time_s;                     /* wall time of the step [s] */
  double preparation_time_s;               /* of which linearisation [s] */
  double feedback_time_s;                  /* of which QP and update [s] */
} vtvl_nmpc_info;

/* Sizes of the OCP and of its QP (mirrors vtvl::NmpcDims). */
typedef struct vtvl_nmpc_dims {
  int nx;              /* states per stage */
  int nu;              /* inputs per stage */
  int ny;              /* tracked outputs per stage */
  int horizon;         /* N */
  int blocks;          /* free input moves (move blocking) */
  int num_variables;   /* of the QP posed */
  int num_constraints; /* of the QP posed */
} vtvl_nmpc_dims;

typedef struct vtvl_nmpc_workspace vtvl_nmpc_workspace; /* opaque */

/* JSON texts of the vehicle, controller and (optional, may be NULL) scenario files; settings NULL =
 * those of the controller file. */
VTVL_API vtvl_error vtvl_nmpc_setup(const char* vehicle_json, const char* controller_json,
                                    const char* scenario_json, const vtvl_nmpc_settings* settings,
                                    vtvl_nmpc_workspace** handle);
/* One step at time t_s (RTI: prepare if not done, then feedback); allocates nothing. info may be NULL. */
VTVL_API vtvl_error vtvl_nmpc_step(vtvl_nmpc_workspace* handle, double t_s, const double x0[VTVL_NX],
                                   const double u_prev[VTVL_NU], double mass_kg, double u_out[VTVL_NU],
                                   vtvl_nmpc_info* info);
/* The RTI split: prepare right after sending a command (shift, linearise for the step at t_s);
 * feedback when the estimate arrives (one QP). */
VTVL_API vtvl_error vtvl_nmpc_prepare(vtvl_nmpc_workspace* handle, double t_s, double mass_kg);
VTVL_API vtvl_error vtvl_nmpc_feedback(vtvl_nmpc_workspace* handle, const double x0[VTVL_NX],
                                       const double u_prev[VTVL_NU], double u_out[VTVL_NU], vtvl_nmpc_info* info);
/* Forget the warm start: the next step starts cold. */
VTVL_API vtvl_error vtvl_nmpc_reset(vtvl_nmpc_workspace* handle);
/* Constant force (NED) [N] and moment (body) [N m] the prediction carries (an observer's estimate). */
VTVL_API vtvl_error vtvl_nmpc_set_disturbance(vtvl_nmpc_workspace* handle, const double force_ned_N[3],
                                              const double moment_body_Nm[3]);
/* The gimbal-side play estimate p_0 [rad] (only with the play in the prediction). */
VTVL_API vtvl_error vtvl_nmpc_set_play(vtvl_nmpc_workspace* handle, const double play_rad[3]);
VTVL_API vtvl_error vtvl_nmpc_dims_get(const vtvl_nmpc_workspace* handle, vtvl_nmpc_dims* dims);
/* The plan of the last step: x (nx x (N+1)) and u (nu x N), column-major; either may be NULL. */
VTVL_API vtvl_error vtvl_nmpc_plan(const vtvl_nmpc_workspace* handle, double* x, double* u);
/* Frees the handle (NULL is accepted). */
VTVL_API vtvl_error vtvl_nmpc_cleanup(vtvl_nmpc_workspace* handle);
VTVL_API const char* vtvl_nmpc_status_string(vtvl_nmpc_status status);

/* ---- EKF ------------------------------------------------------------------------------- */

typedef struct vtvl_ekf_settings {
  size_t size;          /* sizeof(vtvl_ekf_settings), set by the filling calls */
  double rate_hz;       /* nominal update rate [Hz] */
  int model_backlash;   /* the play (and the servo motor) in the process model */
  int model_compliance; /* the mount flex in the process model */
  int use_encoders;     /* correct the gimbal states with encoder samples */
  int use_load_cell;    /* correct the throttle state with load-cell samples */
  int earth_rotation;   /* Earth rate in the gyro model, Coriolis in v_dot */
  int sample_capacity;  /* most samples one update takes [-] */
} vtvl_ekf_settings;

VTVL_API void vtvl_ekf_default_settings(vtvl_ekf_settings* settings);
/* The controller file's ekf block (process_model_includes). */
VTVL_API vtvl_error vtvl_ekf_settings_from_file(const char* controller_json, vtvl_ekf_settings* settings);

/* A command and the instant from which it is held. */
typedef struct vtvl_ekf_command {
  double t_s;          /* start of the hold [s] */
  double u[VTVL_NU];   /* command */
} vtvl_ekf_command;

typedef struct vtvl_ekf_info {
  int status;              /* 0 ok, 1 not set up, 2 non-finite result (state kept) (vtvl::EkfStatus) */
  long imu_samples;        /* IMU samples used since reset */
  long attitude_rejected;  /* attitude samples gated out */
  long position_rejected;  /* position samples gated out */
  double nis;              /* summed NIS of the last update [-] */
  int nis_dof;             /* its degrees of freedom */
} vtvl_ekf_info;

typedef struct vtvl_ekf_workspace vtvl_ekf_workspace; /* opaque */

VTVL_API vtvl_error vtvl_ekf_setup(const char* vehicle_json, const vtvl_ekf_settings* settings,
                                   vtvl_ekf_workspace** handle);
/* Start at t_s from x0, zero gyro bias, fuel_kg on board (< 0: the vehicle's initial fuel). */
VTVL_API vtvl_error vtvl_ekf_reset(vtvl_ekf_workspace* handle, double t_s, const double x0[VTVL_NX], double fuel_kg);
/* Update to t_end_s on the n samples (time order) with the commands held meanwhile (sorted by t_s). */
VTVL_API vtvl_error vtvl_ekf_update(vtvl_ekf_workspace* handle, double t_end_s, const vtvl_sensor_sample* samples,
                                    int n, const vtvl_ekf_command* commands, int n_commands, vtvl_ekf_info* info);
/* The estimate (21-state), the gimbal-side play [rad] (may be NULL) and the controller's mass [kg] (may be NULL). */
VTVL_API vtvl_error vtvl_ekf_state(const vtvl_ekf_workspace* handle, double x[VTVL_NX], double play_rad[3],
                                   double* mass_kg);
VTVL_API vtvl_error vtvl_ekf_cleanup(vtvl_ekf_workspace* handle);

/* ---- disturbance observer -------------------------------------------------------------- */

typedef struct vtvl_observer_settings {
  size_t size;          /* sizeof(vtvl_observer_settings), set by vtvl_observer_default_settings */
  double force_gain;    /* fraction of the innovation force taken per update [-] */
  double moment_gain;   /* fraction of the innovation moment taken per update [-] */
  double force_max_N;   /* clamp on |force| [N] */
  double moment_max_Nm; /* clamp on |moment| [N m] */
  int rk4_substeps;     /* prediction substeps per 0.1 s */
} vtvl_observer_settings;

VTVL_API void vtvl_observer_default_settings(vtvl_observer_settings* settings);

typedef struct vtvl_observer_workspace vtvl_observer_workspace; /* opaque */

/* The prediction model of the vehicle file with the controller file's prediction gravity. */
VTVL_API vtvl_error vtvl_observer_setup(const char* vehicle_json, const char* controller_json,
                                        const vtvl_observer_settings* settings, vtvl_observer_workspace** handle);
VTVL_API vtvl_error vtvl_observer_reset(vtvl_observer_workspace* handle);
/* x_prev the estimate at t_prev; u_before until t_switch, u_after to t; x_now the estimate at t.
 * learn_force 0 holds the force (on the feet). */
VTVL_API vtvl_error vtvl_observer_update(vtvl_observer_workspace* handle, double t_prev, const double x_prev[VTVL_NX],
                                         const double u_before[VTVL_NU], double t_switch,
                                         const double u_after[VTVL_NU], double t, const double x_now[VTVL_NX],
                                         double mass_kg, int learn_force);
VTVL_API vtvl_error vtvl_observer_set_moment_gain(vtvl_observer_workspace* handle, double gain);
VTVL_API vtvl_error vtvl_observer_estimate(const vtvl_observer_workspace* handle, double force_ned_N[3],
                                           double moment_body_Nm[3]);
VTVL_API vtvl_error vtvl_observer_cleanup(vtvl_observer_workspace* handle);

/* ---- backlash inverse ------------------------------------------------------------------ */

typedef struct vtvl_backlash_inverse_settings {
  size_t size;                  /* sizeof(vtvl_backlash_inverse_settings), set by the filling call */
  double half_width_rad[3];     /* play per axis [rad] */
  double travel_limits_rad[3];  /* servo motor travel per axis [rad] */
  double dead_zone_rad;         /* a desired move smaller than this holds the motor [rad] */
} vtvl_backlash_inverse_settings;

/* The vehicle file's play (effects overriding) and motor travel, the controller file's dead zone. */
VTVL_API vtvl_error vtvl_backlash_inverse_settings_from_file(const char* vehicle_json, const char* controller_json,
                                                             vtvl_backlash_inverse_settings* settings);

typedef struct vtvl_backlash_inverse_workspace vtvl_backlash_inverse_workspace; /* opaque */

VTVL_API vtvl_error vtvl_backlash_inverse_setup(const vtvl_backlash_inverse_settings* settings,
                                                vtvl_backlash_inverse_workspace** handle);
/* Play and motor at the command u. */
VTVL_API vtvl_error vtvl_backlash_inverse_reset(vtvl_backlash_inverse_workspace* handle, const double u[VTVL_NU]);
/* The motor command for the gimbal-side command u_desired (throttle passed through). */
VTVL_API vtvl_error vtvl_backlash_inverse_apply(vtvl_backlash_inverse_workspace* handle,
                                                const double u_desired[VTVL_NU], double u_out[VTVL_NU]);
VTVL_API vtvl_error vtvl_backlash_inverse_cleanup(vtvl_backlash_inverse_workspace* handle);

/* ---- mission manager ------------------------------------------------------------------- */

/* Mirrors vtvl::MissionPhase. */
typedef enum vtvl_mission_phase {
  VTVL_PHASE_PAD = 0,
  VTVL_PHASE_TAKEOFF = 1,
  VTVL_PHASE_FLIGHT = 2,
  VTVL_PHASE_TERMINAL_DESCENT = 3,
  VTVL_PHASE_TOUCHDOWN = 4,
  VTVL_PHASE_ENGINES_OFF = 5,
  VTVL_PHASE_LANDED = 6,
  VTVL_PHASE_ABORT = 7
} vtvl_mission_phase;

typedef struct vtvl_mission_status {
  vtvl_mission_phase phase;   /* current phase */
  int engine_on;              /* the engine switch */
  int controller_active;      /* the NMPC is stepped (not after touchdown) */
  int throttle_idle;          /* touchdown detected: the throttle ramps to idle */
  double touchdown_detected_s; /* -1 until detected [s] */
} vtvl_mission_status;

typedef struct vtvl_mission_workspace vtvl_mission_workspace; /* opaque */

/* The flight plan of the scenario (landing block) and the controller file's mission block;
 * sample_capacity: most samples one vtvl_mission_on_samples call takes. */
VTVL_API vtvl_error vtvl_mission_setup(const char* vehicle_json, const char* controller_json,
                                       const char* scenario_json, int sample_capacity,
                                       vtvl_mission_workspace** handle);
VTVL_API vtvl_error vtvl_mission_start(vtvl_mission_workspace* handle, double t_s); /* pad -> take-off */
VTVL_API vtvl_error vtvl_mission_on_samples(vtvl_mission_workspace* handle, const vtvl_sensor_sample* samples, int n);
/* At a control instant with the estimate (may replan the flight plan on an abort). */
VTVL_API vtvl_error vtvl_mission_on_control_instant(vtvl_mission_workspace* handle, double t_s,
                                                    const double x_est[VTVL_NX]);
VTVL_API vtvl_error vtvl_mission_status_get(const vtvl_mission_workspace* handle, vtvl_mission_status* status);
/* The flight plan's position [m] and velocity [m/s] at t_s (either may be NULL). */
VTVL_API vtvl_error vtvl_mission_plan(const vtvl_mission_workspace* handle, double t_s, double position_ned_m[3],
                                      double velocity_ned_m_s[3]);
VTVL_API vtvl_error vtvl_mission_cleanup(vtvl_mission_workspace* handle);
VTVL_API const char* vtvl_mission_phase_string(vtvl_mission_phase phase);

/* ---- the flight software ----------------------------------------------------------------- */

typedef struct vtvl_fsw_settings {
  size_t size;                  /* sizeof(vtvl_fsw_settings), set by vtvl_fsw_settings_from_file */
  vtvl_nmpc_method nmpc_method; /* SQP or RTI */
  double max_solve_time_s;      /* the NMPC's wall-time cap per step [s]; 0 = no cap (deterministic) */
  int flight_test;              /* 1: the flight plan and the mission manager; 0: the scenario's reference */
  int disturbance_observer;     /* 1: offset-free NMPC */
  int sample_capacity;          /* samples buffered between control instants [-] */
} vtvl_fsw_settings;

/* The controller file's method, the scenario's landing mode (flight_test or not), the observer on,
 * the wall-time cap 0.05 s, 4096 samples. */
VTVL_API vtvl_error vtvl_fsw_settings_from_file(const char* controller_json, const char* scenario_json,
                                                vtvl_fsw_settings* settings);

/* What a control instant produced. */
typedef struct vtvl_fsw_output {
  double u_controller[VTVL_NU]; /* the controller's command (gimbal side of the play) */
  double u_motor[VTVL_NU];      /* what the actuators get from t_apply (after the backlash inverse) */
  double x_est[VTVL_NX];        /* the estimate at the instant */
  double mass_kg;               /* the controller's mass [kg] */
  double disturbance_force_ned_N[3];   /* the observer's estimate [N] */
  double disturbance_moment_body_Nm[3]; /* [N m] */
  int nmpc_stepped;             /* the NMPC ran (0 after touchdown) */
  vtvl_nmpc_info nmpc;          /* its statistics (when it ran) */
  vtvl_mission_phase phase;     /* the mission's phase (VTVL_PHASE_FLIGHT outside flight-test mode) */
  int engine_on;                /* the engine switch */
} vtvl_fsw_output;

typedef struct vtvl_fsw_workspace vtvl_fsw_workspace; /* opaque */

VTVL_API vtvl_error vtvl_fsw_setup(const char* vehicle_json, const char* controller_json, const char* scenario_json,
                                   const vtvl_fsw_settings* settings, vtvl_fsw_workspace** handle);
/* Start (t = 0) from the estimate x0 with the command u0 in force; the mission takes off. */
VTVL_API vtvl_error vtvl_fsw_reset(vtvl_fsw_workspace* handle, const double x0[VTVL_NX], const double u0[VTVL_NU]);
/* Sensor rate: the samples that arrived up to t_s (time order). */
VTVL_API vtvl_error vtvl_fsw_sensors(vtvl_fsw_workspace* handle, double t_s, const vtvl_sensor_sample* samples, int n);
/* Control instant t_s: estimator -> mission -> observer -> NMPC -> backlash inverse; the new command
 * goes to the actuators from t_apply_s (the compute delay). out may be NULL. */
VTVL_API vtvl_error vtvl_fsw_step(vtvl_fsw_workspace* handle, double t_s, double t_apply_s, vtvl_fsw_output* out);
/* Actuator rate: the command to hold from t_s and the engine switch (engine_on may be NULL). */
VTVL_API vtvl_error vtvl_fsw_actuators(vtvl_fsw_workspace* handle, double t_s, double u_out[VTVL_NU], int* engine_on);
VTVL_API vtvl_error vtvl_fsw_cleanup(vtvl_fsw_workspace* handle);

#define VTVL_FSW_MAX_EVENTS 16 /* mission events vtvl_fsw_status reports (the first ones) */

/* The flight software's telemetry at t_s, once it has read the samples up to t_s (what the
 * closed loop records, and what software in the loop sends the plant back). */
typedef struct vtvl_fsw_status {
  double t_s;
  double x_est[VTVL_NX];            /* the estimate of the last control instant */
  double mass_kg;                   /* the controller's mass (believed fuel) [kg] */
  double u_applied[VTVL_NU];        /* the command in force at t_s, before the mission's throttle ramp */
  double throttle_applied;          /* its throttle with the ramp (after touchdown) */
  double u_pending[VTVL_NU];        /* the last control instant's motor command, ramp applied at t_s */
  double plan_position_ned_m[3];    /* where the controllers are sent at t_s [m] */
  double plan_target_ned_m[3];      /* the flight plan's target (flight-test mode) [m] */
  int flight_test;                  /* 1: the mission manager flies */
  vtvl_mission_phase phase;         /* VTVL_PHASE_FLIGHT outside flight-test mode */
  int engine_on;                    /* the engine switch */
  double touchdown_detected_s;      /* -1 until detected [s] */
  double controller_time_s;         /* the last control instant's controller wall time [s] */
  int command_non_finite;           /* its command was not finite (the last one held) */
  int n_events;                     /* mission events so far (at most VTVL_FSW_MAX_EVENTS reported) */
  double event_t_s[VTVL_FSW_MAX_EVENTS];
  vtvl_mission_phase event_phase[VTVL_FSW_MAX_EVENTS]; /* the phase entered */
  const char* abort_reason;         /* "" unless aborted; valid until the next call on the handle */
} vtvl_fsw_status;

VTVL_API vtvl_error vtvl_fsw_status_get(const vtvl_fsw_workspace* handle, double t_s, vtvl_fsw_status* status);

/* ---- the prediction model ---------------------------------------------------------------- */

typedef struct vtvl_model_workspace vtvl_model_workspace; /* opaque */

/* The NMPC's prediction model: the vehicle file, the controller file's prediction gravity and RK4 substeps. */
VTVL_API vtvl_error vtvl_model_setup(const char* vehicle_json, const char* controller_json,
                                     vtvl_model_workspace** handle);
/* x_next = the state after dt_s with u held (RK4, the controller file's substeps) at mass_kg. */
VTVL_API vtvl_error vtvl_model_step(const vtvl_model_workspace* handle, double dt_s, const double x[VTVL_NX],
                                    const double u[VTVL_NU], double mass_kg, double x_next[VTVL_NX]);
/* The hover equilibrium at mass_kg (at the origin) and its trim input (either may be NULL);
 * mass_kg < 0: the vehicle's initial mass. */
VTVL_API vtvl_error vtvl_model_hover(const vtvl_model_workspace* handle, double mass_kg, double x[VTVL_NX],
                                     double u[VTVL_NU]);
/* The vehicle's initial mass [kg]. */
VTVL_API vtvl_error vtvl_model_initial_mass(const vtvl_model_workspace* handle, double* mass_kg);
VTVL_API vtvl_error vtvl_model_cleanup(vtvl_model_workspace* handle);

#ifdef __cplusplus
}
#endif

#endif /* VTVL_H */
