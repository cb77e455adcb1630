/* redyn_fmu.h: the FMI-version-independent core of a redyn FMU (redyn_fmu.c and the
 * files it lists, one concept each), as the FMI layers see it.
 *
 * One instance holds every value of the FMU in plain arrays (no pointer into the
 * model, no global state): several instances run side by side in one process. The
 * FMI 2.0 and 3.0 layers (fmi2.c, fmi3.c) own the memory, translate modes and status
 * codes, and pass messages on to their importer's logger through rf_instance.log.
 *
 * Units are SI (m, m/s, Pa, rad, V, s). The model's sizes, value references and
 * functions are in the generated redyn_fmu_model.h.
 */
#ifndef REDYN_FMU_H
#define REDYN_FMU_H

#include <stddef.h>
#include "redyn_fmu_model.h"

#define RF_OK 0
#define RF_WARNING 1
#define RF_ERROR 2
#define RF_DISCARD 3         /* a step that could not be completed: the state stays at its start */

/* Where an instance is in the FMI life cycle (the same phases in FMI 2.0 and 3.0). */
#define RF_INSTANTIATED 0
#define RF_INITIALIZATION 1
#define RF_RUNNING 2          /* event, continuous-time or step mode */
#define RF_TERMINATED 3

/* Every value of an instance: what an FMU state (get/set/serialize) copies. */
typedef struct {
  double time;                 /* s */
  double u[RF_N_U];            /* V, valve inputs */
  double p[RF_N_P];            /* hydraulic and friction parameters (SI) */
  double q0[RF_N_Q];           /* rad, initial joint coordinates */
  double qdot0[RF_N_Q];        /* rad/s, initial joint velocities (RF_GIVEN) */
  double pcap0[RF_N_ACT];      /* Pa, initial cap-side pressures (RF_GIVEN) */
  double prod0[RF_N_ACT];      /* Pa, initial rod-side pressures */
  double ps0;                  /* Pa, initial supply pressure (RF_HAS_PS) */
  int ps0_set;                 /* ps0 given (else: the supply's pressure at rest) */
  double rtol;                 /* -, redyn's BDF in doStep */
  double z[RF_N_Z];            /* state of eq. 33 (SI) */
  double zdot[RF_N_Z];         /* cache: dz/dt */
  double y[RF_N_Y];            /* cache: outputs */
  double jac[RF_N_JAC];        /* cache: d[zdot; y]/d[z; u], column-major */
  int have_zdot, have_y, have_jac;
  int z_ready;                 /* z is the rest state of q0, prod0 (or set since) */
  int p_checked;               /* supply > tank + compensator checked for these p */
  int rtol_set;                /* rtol set explicitly: the importer's tolerance yields */
  int phase;                   /* RF_INSTANTIATED ... RF_TERMINATED */
  int carry_ok;                /* carry holds the integration up to (time, z): doStep goes on */
  double carry[RF_CARRY_DOUBLES];   /* redyn's BDF carried across doStep calls */
  int brake_fixed;             /* the master set the brake's state: doStep does not switch it */
  int brake_started;           /* the rule was checked at the run's start */
  int brake_restart;           /* a switch at the last step's end: the next begins afresh */
  int brake_switches;          /* the brake's switches so far */
  double brake_last;           /* s, the time of the last switch */
} rf_values;

/* log(owner, status, category, message): the FMI layer's bridge to its logger. */
typedef void (*rf_log_fn)(void* owner, int status, const char* category, const char* message);

typedef struct {
  rf_values v;
  rf_log_fn log;
  void* owner;
  int logging_on;
} rf_instance;

/* Why an FMU may not be instantiated with this token for this kind (model exchange or
 * co-simulation): token_mismatch where the token is not the FMU's, else NULL or a message. */
const char* rf_instantiation_problem(const char* token, int model_exchange,
                                     const char* token_mismatch);
void rf_init(rf_instance* inst, rf_log_fn log, void* owner, int logging_on);
void rf_reset(rf_instance* inst);
void rf_message(rf_instance* inst, int status, const char* fmt, ...);

/* The tolerance an importer proposes (FMI 2.0 setupExperiment, 3.0 enterInitializationMode). */
int rf_propose_tolerance(rf_instance* inst, double tolerance);
int rf_exit_initialization(rf_instance* inst);

/* Get and set by value reference (redyn_values.c). */
int rf_get(rf_instance* inst, unsigned vr, double* value);
int rf_set(rf_instance* inst, unsigned vr, double value);

/* Model exchange (redyn_exchange.c) */
int rf_set_time(rf_instance* inst, double time);
int rf_set_states(rf_instance* inst, const double* x, size_t n);
int rf_get_states(rf_instance* inst, double* x, size_t n);
int rf_get_derivatives(rf_instance* inst, double* dx, size_t n);
int rf_get_nominals(rf_instance* inst, double* x, size_t n);

/* Co-simulation: advance by h seconds with the inputs held (redyn's BDF; redyn_step.c). */
int rf_do_step(rf_instance* inst, double t, double h);

/* The swing brake in model exchange (redyn_brake.c): the RF_N_EVENTS event indicators
 * and the discrete update at an event (*changed: it switched, z may jump). */
int rf_brake_indicators(rf_instance* inst, double e[]);
int rf_brake_event(rf_instance* inst, int* changed);

/* Directional (adjoint = 0) or adjoint (adjoint = 1) derivatives of the unknowns
 * (derivatives, outputs) with respect to the knowns (states, inputs):
 * out = J seed (n_unknown), or out = J^T seed (n_known) (redyn_exchange.c). */
int rf_derivative(rf_instance* inst, const unsigned* unknowns, size_t n_unknown,
                  const unsigned* knowns, size_t n_known, const double* seed, double* out,
                  int adjoint);

/* FMU states as bytes: a tag (the FMU's token) and the rf_values (redyn_state.c). */
size_t rf_serialized_size(void);
void rf_serialize(const rf_values* state, unsigned char* bytes);
int rf_deserialize(rf_instance* inst, const unsigned char* bytes, size_t size, rf_values* state);

#endif /* REDYN_FMU_H */
