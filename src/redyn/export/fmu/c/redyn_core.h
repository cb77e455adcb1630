/* redyn_core.h: what the files of the core (redyn_fmu.c, redyn_initial.c, redyn_values.c,
 * redyn_exchange.c, redyn_step.c, redyn_state.c, redyn_brake.c) share among themselves;
 * the FMI layers (fmi2.c, fmi3*.c) see redyn_fmu.h only.
 *
 * Every rf_ensure_* returns RF_OK with the instance's cache filled for its values now,
 * or a status (with a message naming the time) when the model cannot be evaluated there.
 */
#ifndef REDYN_CORE_H
#define REDYN_CORE_H

#include "redyn_fmu.h"

#define IN_RANGE(vr, first, n) ((vr) >= (unsigned)(first) && (vr) < (unsigned)(first) + (unsigned)(n))

/* The variable's name (rf_names), "(unknown)" beyond the last value reference. */
const char* rf_name_of(unsigned vr);
/* 1 if the n values x are all finite. */
int rf_all_finite(const double* x, int n);
/* Forget the cached zdot, y and Jacobian (after any change of time, z, u or p). */
void rf_invalidate(rf_instance* inst);

/* The rules between the parameters (redyn_initial.c): RF_OK, or RF_ERROR naming the rule. */
int rf_check_parameters(rf_instance* inst);
/* z at the initial state of the initial.* parameters unless set since (redyn_initial.c). */
int rf_ensure_state(rf_instance* inst);

/* The model at (z, u, p), cached (redyn_fmu.c): outputs y (RF_ERROR where not finite),
 * dz/dt of eq. 33 (RF_DISCARD where not finite: an importer may retry a shorter step),
 * the Jacobian d[zdot; y]/d[z; u] (RF_ERROR). */
int rf_ensure_outputs(rf_instance* inst);
int rf_ensure_derivatives(rf_instance* inst);
int rf_ensure_jacobian(rf_instance* inst);

/* The swing brake (redyn_brake.c): doStep's integration with it switched (without a brake,
 * or with its state set by the master, the carried step alone); its rule at the run's
 * start (the end of initialization): engaged at rest; its state (0 released, 1 engaged,
 * 2 slipping). */
int rf_brake_step(rf_instance* inst, double t, double h, int restart);
void rf_brake_start(rf_instance* inst);
double rf_brake_state(rf_instance* inst);

#endif /* REDYN_CORE_H */
