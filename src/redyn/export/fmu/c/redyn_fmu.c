/* redyn_fmu.c: the core of a redyn FMU, shared by the FMI 2.0 and 3.0 layers: an
 * instance's life cycle (instantiation checks, reset, tolerance, end of initialization),
 * its messages, and its cache of the model evaluated at its values (outputs, eq. 33's
 * right-hand side and exact Jacobian).
 *
 * The core is one concept a file (redyn_core.h lists what they share):
 *   redyn_initial.c   the rules between parameters and the initial state (experiment_state)
 *   redyn_values.c    get and set by value reference, every inadmissible value refused
 *   redyn_exchange.c  model exchange: states, derivatives, nominals, partial derivatives
 *   redyn_step.c      co-simulation: doStep, redyn's BDF carried from step to step
 *   redyn_brake.c     the swing brake switched within doStep; model exchange's events
 *   redyn_state.c     FMU states as bytes (serialize, deserialize)
 * Every value the model would reject is refused with a message naming the variable, as
 * redyn's HydraulicSystem.parameter_vector and .equilibrium refuse it, and the call returns
 * RF_ERROR: nothing is computed from an inadmissible value, no NaN leaves.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "redyn_core.h"

const char* rf_name_of(unsigned vr) {
  return vr < RF_N_VR ? rf_names[vr] : "(unknown)";
}

int rf_all_finite(const double* x, int n) {
  int i;
  for (i = 0; i < n; ++i) if (!isfinite(x[i])) return 0;
  return 1;
}

void rf_invalidate(rf_instance* inst) {
  inst->v.have_zdot = inst->v.have_y = inst->v.have_jac = 0;
}

void rf_message(rf_instance* inst, int status, const char* fmt, ...) {
  char text[1024];
  va_list args;
  if (inst->log == NULL || (status == RF_OK && !inst->logging_on)) return;
  va_start(args, fmt);
  vsnprintf(text, sizeof text, fmt, args);
  va_end(args);
  inst->log(inst->owner, status, status == RF_ERROR ? "logStatusError" : status == RF_DISCARD
            ? "logStatusDiscard" : status == RF_OK ? "logEvents" : "logStatusWarning", text);
}

/* -------------------------------------------------------------------- life cycle */

const char* rf_instantiation_problem(const char* token, int model_exchange,
                                     const char* token_mismatch) {
  if (token == NULL || strcmp(token, RF_TOKEN) != 0) return token_mismatch;
  if (model_exchange && !RF_HAS_ME)
    return "this FMU was exported for co-simulation only (redyn export fmu --kind cs)";
  if (!model_exchange && !RF_HAS_CS)
    return "this FMU was exported for model exchange only (redyn export fmu --kind me)";
  return NULL;
}

void rf_init(rf_instance* inst, rf_log_fn log, void* owner, int logging_on) {
  inst->log = log;
  inst->owner = owner;
  inst->logging_on = logging_on;
  rf_reset(inst);
}

void rf_reset(rf_instance* inst) {
  memset(&inst->v, 0, sizeof inst->v);
  memcpy(inst->v.p, rf_p_start, sizeof inst->v.p);
  memcpy(inst->v.q0, rf_q0_start, sizeof inst->v.q0);
  memcpy(inst->v.qdot0, rf_qdot0_start, sizeof inst->v.qdot0);
  memcpy(inst->v.pcap0, rf_pcap0_start, sizeof inst->v.pcap0);
  memcpy(inst->v.prod0, rf_prod0_start, sizeof inst->v.prod0);
  inst->v.ps0 = rf_ps0_start;
  inst->v.ps0_set = RF_PS0_GIVEN;
  inst->v.rtol = RF_DEFAULT_RTOL;
  inst->v.phase = RF_INSTANTIATED;
}

int rf_propose_tolerance(rf_instance* inst, double tolerance) {
  if (inst->v.rtol_set) return RF_OK;        /* the rtol parameter, set explicitly, wins */
  if (!(tolerance >= RF_MIN_RTOL && tolerance <= RF_MAX_RTOL)) {
    rf_message(inst, RF_WARNING, "the tolerance %g is outside [%g, 1): rtol stays %g",
               tolerance, RF_MIN_RTOL, inst->v.rtol);
    return RF_WARNING;
  }
  inst->v.rtol = tolerance;
  return RF_OK;
}

int rf_exit_initialization(rf_instance* inst) {
  if (rf_check_parameters(inst) != RF_OK || rf_ensure_state(inst) != RF_OK) return RF_ERROR;
  rf_brake_start(inst);            /* the swing brake engaged at rest (redyn_brake.c) */
  inst->v.phase = RF_RUNNING;
  return RF_OK;
}

/* -------------------------------------------------------------------- the model, cached */

int rf_ensure_outputs(rf_instance* inst) {
  if (rf_ensure_state(inst) != RF_OK) return RF_ERROR;
  if (!inst->v.have_y) {
    if (rf_model_outputs(inst->v.z, inst->v.u, inst->v.p, inst->v.y) != 0
        || !rf_all_finite(inst->v.y, RF_N_Y)) {
      rf_message(inst, RF_ERROR, "the outputs are not finite at t = %.9g s: the state is "
                 "beyond the mechanism's reach (a singular or unreachable configuration)",
                 inst->v.time);
      return RF_ERROR;
    }
    inst->v.have_y = 1;
  }
  return RF_OK;
}

int rf_ensure_derivatives(rf_instance* inst) {
  if (rf_ensure_state(inst) != RF_OK || rf_check_parameters(inst) != RF_OK) return RF_ERROR;
  /* (returns RF_DISCARD for a state beyond the mechanism's reach) */
  if (!inst->v.have_zdot) {
    if (rf_model_rhs(inst->v.z, inst->v.u, inst->v.p, inst->v.zdot) != 0) {
      /* fmi*Discard: the importer's integrator may retry with a shorter step */
      rf_message(inst, RF_DISCARD, "the state derivatives (eq. 33) are not finite at t = "
                 "%.9g s: a singular or unreachable configuration", inst->v.time);
      return RF_DISCARD;
    }
    inst->v.have_zdot = 1;
  }
  return RF_OK;
}

int rf_ensure_jacobian(rf_instance* inst) {
  if (rf_ensure_state(inst) != RF_OK || rf_check_parameters(inst) != RF_OK) return RF_ERROR;
  if (!inst->v.have_jac) {
    if (rf_model_jacobian(inst->v.z, inst->v.u, inst->v.p, inst->v.jac) != 0) {
      rf_message(inst, RF_ERROR, "the Jacobian of eq. 33 is not finite at t = %.9g s: a "
                 "singular or unreachable configuration", inst->v.time);
      return RF_ERROR;
    }
    inst->v.have_jac = 1;
  }
  return RF_OK;
}
