/* redyn_exchange.c: model exchange: the continuous states, their derivatives (eq. 33's
 * right-hand side) and nominals, and the directional and adjoint derivatives of the
 * unknowns (derivatives, outputs) with respect to the knowns (states, inputs) from eq. 33's
 * exact Jacobian. The swing brake's event indicators and discrete update are
 * redyn_brake.c's.
 */
#include <string.h>

#include "redyn_core.h"

#define N_ROWS (RF_N_Z + RF_N_Y)   /* rows of the Jacobian: zdot, y; columns: z, u */

static int check_size(rf_instance* inst, size_t n, size_t expected, const char* what) {
  if (n == expected) return RF_OK;
  rf_message(inst, RF_ERROR, "%s: %u values given, the model has %u", what, (unsigned)n,
             (unsigned)expected);
  return RF_ERROR;
}

int rf_set_time(rf_instance* inst, double time) {
  inst->v.time = time;     /* eq. 33 is autonomous: nothing cached depends on t */
  return RF_OK;
}

int rf_set_states(rf_instance* inst, const double* x, size_t n) {
  if (check_size(inst, n, RF_N_Z, "continuous states") != RF_OK) return RF_ERROR;
  if (!rf_all_finite(x, RF_N_Z)) {
    rf_message(inst, RF_ERROR, "the continuous states set at t = %.9g s are not finite",
               inst->v.time);
    return RF_ERROR;
  }
  memcpy(inst->v.z, x, sizeof inst->v.z);
  inst->v.z_ready = 1;
  inst->v.carry_ok = 0;
  rf_invalidate(inst);
  return RF_OK;
}

int rf_get_states(rf_instance* inst, double* x, size_t n) {
  if (check_size(inst, n, RF_N_Z, "continuous states") != RF_OK
      || rf_ensure_state(inst) != RF_OK) return RF_ERROR;
  memcpy(x, inst->v.z, sizeof inst->v.z);
  return RF_OK;
}

int rf_get_derivatives(rf_instance* inst, double* dx, size_t n) {
  int status;
  if (check_size(inst, n, RF_N_Z, "state derivatives") != RF_OK) return RF_ERROR;
  if ((status = rf_ensure_derivatives(inst)) != RF_OK) return status;
  memcpy(dx, inst->v.zdot, sizeof inst->v.zdot);
  return RF_OK;
}

int rf_get_nominals(rf_instance* inst, double* x, size_t n) {
  if (check_size(inst, n, RF_N_Z, "nominals") != RF_OK) return RF_ERROR;
  memcpy(x, rf_z_nominal, sizeof rf_z_nominal);
  return RF_OK;
}

/* -------------------------------------------------------------------- partial derivatives */

static int row_of(unsigned vr) {
  if (IN_RANGE(vr, RF_VR_DZ, RF_N_Z)) return (int)(vr - RF_VR_DZ);
  if (IN_RANGE(vr, RF_VR_Y, RF_N_Y)) return RF_N_Z + (int)(vr - RF_VR_Y);
  return -1;
}

static int column_of(unsigned vr) {
  if (IN_RANGE(vr, RF_VR_Z, RF_N_Z)) return (int)(vr - RF_VR_Z);
  if (IN_RANGE(vr, RF_VR_U, RF_N_U)) return RF_N_Z + (int)(vr - RF_VR_U);
  return -1;
}

int rf_derivative(rf_instance* inst, const unsigned* unknowns, size_t n_unknown,
                  const unsigned* knowns, size_t n_known, const double* seed, double* out,
                  int adjoint) {
  size_t i, j;
  for (i = 0; i < n_unknown; ++i)
    if (row_of(unknowns[i]) < 0) {
      rf_message(inst, RF_ERROR, "derivatives: '%s' is not an unknown of the Jacobian (state "
                 "derivatives and outputs are)", rf_name_of(unknowns[i]));
      return RF_ERROR;
    }
  for (j = 0; j < n_known; ++j)
    if (column_of(knowns[j]) < 0) {
      rf_message(inst, RF_ERROR, "derivatives: '%s' is not a known of the Jacobian (states "
                 "and inputs are)", rf_name_of(knowns[j]));
      return RF_ERROR;
    }
  if (rf_ensure_jacobian(inst) != RF_OK) return RF_ERROR;
  for (i = 0; i < (adjoint ? n_known : n_unknown); ++i) out[i] = 0;
  for (i = 0; i < n_unknown; ++i)
    for (j = 0; j < n_known; ++j) {
      double a = inst->v.jac[row_of(unknowns[i]) + N_ROWS * column_of(knowns[j])];
      if (adjoint) out[j] += a * seed[i];
      else out[i] += a * seed[j];
    }
  return RF_OK;
}
