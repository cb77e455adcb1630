/* redyn_step.c: co-simulation's doStep: eq. 33 integrated over the communication step
 * with the inputs held by redyn's BDF, carried from one step to the next in the instance
 * (rf_model_carried_step: history re-based on each new input, restarted only where a step
 * does not start where the last ended, or after a switch of the swing brake at the last
 * step's end). The brake is switched within the step by redyn_brake.c. A step the BDF
 * cannot complete returns RF_DISCARD with the reason, as redyn.simulate keeps the run so far.
 */
#include <math.h>

#include "redyn_core.h"

int rf_do_step(rf_instance* inst, double t, double h) {
  static const char* const why[] = {"", "more integrator steps than allowed",
    "the step size fell below its minimum",
    "the right-hand side or its Jacobian is not finite (a singular or unreachable "
    "configuration)", "a state, input or parameter is not finite"};
  int status, restart;
  if (!(h > 0 && isfinite(h) && isfinite(t))) {
    rf_message(inst, RF_ERROR, "doStep needs a finite communication point and a step > 0 s, "
               "got t = %g s, h = %g s", t, h);
    return RF_ERROR;
  }
  if (rf_check_parameters(inst) != RF_OK || rf_ensure_state(inst) != RF_OK) return RF_ERROR;
  /* The integration goes on from the last step where this one starts where it ended
   * (to rounding of the communication points); else it begins afresh at (t, z). */
  restart = !(inst->v.carry_ok && fabs(t - inst->v.time) <= 1e-9 * h) || inst->v.brake_restart;
  inst->v.carry_ok = inst->v.brake_restart = 0;
  inst->v.time = t;
  status = rf_brake_step(inst, t, h, restart);    /* the swing brake switched within */
  if (status != 0) {     /* as redyn.simulate: the run so far is kept, with the reason */
    rf_message(inst, RF_DISCARD, "doStep from t = %.9g s over %.6g s: redyn's BDF failed (%s); "
               "the state stays at the last successful time t = %.9g s (its outputs can be "
               "read; a shorter step, other inputs or parameters may continue)", t, h,
               status >= 1 && status <= 4 ? why[status] : "unknown failure", t);
    rf_invalidate(inst);
    return RF_DISCARD;
  }
  inst->v.time = t + h;
  inst->v.carry_ok = 1;
  rf_invalidate(inst);
  return RF_OK;
}
