/* vtvl C API: the NMPC of paper section 3 behind an opaque handle.
 *
 * Lifecycle (OSQP style): vtvl_nmpc_default_settings -> vtvl_nmpc_setup (the
 * only call that allocates) -> vtvl_nmpc_step ... -> vtvl_nmpc_cleanup.
 * Every function returns a vtvl_error for misuse (null pointers, bad files,
 * a step before setup); the solver's own outcome is info->status. A step never
 * writes NaN: on any failure u_out is the shifted previous plan or hover trim,
 * clipped to the bounds. No C++ exception crosses this interface.
 *
 * Units SI, angles in radians. State x (21): quaternion body->NED (w,x,y,z),
 * body rates, NED position, NED velocity, gimbal angles, gimbal rates, throttle
 * state and its rate. Input u (4): gimbal commands x, y, z and throttle ratio.
 */
#ifndef VTVL_H
#define VTVL_H

#if defined(_WIN32)
#define VTVL_API __declspec(dllexport)
#else
#define VTVL_API __attribute__((visibility("default")))
#endif

#ifdef __cplusplus
extern "C" {
#endif

#define VTVL_NX 21 /* model states */
#define VTVL_NU 4  /* inputs */

/* Misuse and setup errors, apart from the solver status. */
typedef enum vtvl_error {
  VTVL_OK = 0,                 /* success */
  VTVL_ERROR_NULL_ARGUMENT = 1, /* a required pointer was NULL */
  VTVL_ERROR_INVALID_INPUT = 2, /* a file or a setting was rejected (see vtvl_last_error_message) */
  VTVL_ERROR_NOT_SETUP = 3,    /* the handle was not set up */
  VTVL_ERROR_NO_REFERENCE = 4, /* step needs a scenario, none was given to setup */
  VTVL_ERROR_OUT_OF_MEMORY = 5, /* allocation failed in setup */
  VTVL_ERROR_INTERNAL = 6      /* an unexpected exception (see vtvl_last_error_message) */
} vtvl_error;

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

/* Where the command of a step came from. */
typedef enum vtvl_nmpc_command_source {
  VTVL_NMPC_COMMAND_OPTIMIZED = 0,    /* u_0 of this step's solution */
  VTVL_NMPC_COMMAND_SHIFTED_PLAN = 1, /* fallback: the previous plan shifted by one sample */
  VTVL_NMPC_COMMAND_HOVER_TRIM = 2    /* fallback: zero gimbal, hover throttle */
} vtvl_nmpc_command_source;

typedef enum vtvl_nmpc_method {
  VTVL_NMPC_METHOD_FROM_FILE = 0, /* controller.json nmpc.solver.method */
  VTVL_NMPC_METHOD_SQP = 1,       /* SQP to convergence */
  VTVL_NMPC_METHOD_RTI = 2        /* real-time iteration */
} vtvl_nmpc_method;

typedef enum vtvl_nmpc_qp_formulation {
  VTVL_NMPC_QP_FROM_FILE = 0, /* controller.json nmpc.solver.qp_formulation (default condensed) */
  VTVL_NMPC_QP_CONDENSED = 1, /* states eliminated: a small dense-structured KKT (the default) */
  VTVL_NMPC_QP_SPARSE = 2     /* the multiple-shooting QP over states and inputs */
} vtvl_nmpc_qp_formulation;

/* Overrides of the controller file; vtvl_nmpc_default_settings keeps the file's values. */
typedef struct vtvl_nmpc_settings {
  vtvl_nmpc_method method;  /* SQP or RTI, or as in the file */
  int max_sqp_iterations;   /* SQP iteration cap; 0 = from the file */
  double tolerance;         /* KKT tolerance; 0 = from the file */
  double max_solve_time_s;  /* wall-time cap per step [s]; 0 = none, < 0 = default (0.05 s) */
  int rk4_substeps;         /* RK4 substeps per sample; 0 = from the file */
  int velocity_reference_zero; /* 1: v_r = 0; 0: v_r = d p_r / dt */
  vtvl_nmpc_qp_formulation qp_formulation; /* condensed or sparse QP, or as in the file */
} vtvl_nmpc_settings;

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

typedef struct vtvl_nmpc_workspace vtvl_nmpc_workspace; /* opaque */

VTVL_API void vtvl_nmpc_default_settings(vtvl_nmpc_settings* settings);
/* JSON texts of the vehicle, controller and (optional, may be NULL) scenario files. */
VTVL_API vtvl_error vtvl_nmpc_setup(const char* vehicle_json, const char* controller_json,
                                    const char* scenario_json, const vtvl_nmpc_settings* settings,
                                    vtvl_nmpc_workspace** handle);
/* One step at time t_s; allocates nothing. info may be NULL. */
VTVL_API vtvl_error vtvl_nmpc_step(vtvl_nmpc_workspace* handle, double t_s, const double x0[VTVL_NX],
                                   const double u_prev[VTVL_NU], double mass_kg, double u_out[VTVL_NU],
                                   vtvl_nmpc_info* info);
/* Frees the handle (NULL is accepted). */
VTVL_API vtvl_error vtvl_nmpc_cleanup(vtvl_nmpc_workspace* handle);

VTVL_API const char* vtvl_error_string(vtvl_error code);
VTVL_API const char* vtvl_nmpc_status_string(vtvl_nmpc_status status);
/* Detail of the last error of this thread ("" if none). */
VTVL_API const char* vtvl_last_error_message(void);

#ifdef __cplusplus
}
#endif

#endif /* VTVL_H */
