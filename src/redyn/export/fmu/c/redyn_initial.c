/* redyn_initial.c: the checks of an instance's parameters and its initial state.
 *
 * The initial state is redyn.simulate's (HydraulicSystem.experiment_state): rest at the
 * joint angles initial.q_* with rod-side pressures initial.p_rod_*, the cap-side
 * pressures from the static balance A1 P1 - A2 P2 = f, J^T f = G; or (RF_GIVEN) both
 * chamber pressures and the joint velocities initial.qdot_* given; spools closed; a
 * supply whose pressure is a state (RF_HAS_PS) at initial.p_supply, or, if that is not
 * set, at its pressure with every valve closed. An inconsistent one is refused with a
 * message naming the variable and the configuration (angles in deg), as
 * HydraulicSystem.equilibrium refuses it.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "redyn_core.h"

/* The rules between parameters (initial.py margins, hydraulics.rules.check_values). */
int rf_check_parameters(rf_instance* inst) {
  double margins[RF_N_MARGINS];
  int k;
  if (inst->v.p_checked) return RF_OK;
  if (rf_model_margins(inst->v.p, margins) != 0) {
    rf_message(inst, RF_ERROR, "the rules between the parameters cannot be evaluated (not "
               "finite)");
    return RF_ERROR;
  }
  for (k = 0; k < RF_N_MARGINS; ++k)
    if (!(rf_margin_strict[k] ? margins[k] > 0 : margins[k] >= 0)) {
      rf_message(inst, RF_ERROR, "%s (short by %.6g); change the parameters before the run "
                 "starts", rf_margin_text[k], -margins[k]);
      return RF_ERROR;
    }
  inst->v.p_checked = 1;
  return RF_OK;
}

static void describe_q0(const rf_instance* inst, char* text, size_t size) {
  size_t used = 0;
  int i;
  text[0] = '\0';
  for (i = 0; i < RF_N_Q && used < size; ++i)
    used += (size_t)snprintf(text + used, size - used, "%s%s = %.6g deg", i ? ", " : "",
                             rf_names[RF_VR_Q0 + i], inst->v.q0[i] * 180.0 / 3.14159265358979323846);
}

static int check_pressure(rf_instance* inst, unsigned vr, double value, double low,
                          const char* low_text, double highest) {
  if (value > low && value <= highest) return RF_OK;
  rf_message(inst, RF_ERROR, "inconsistent initial state: %s = %.4g MPa must lie in (%s, P_s = "
             "%.4g MPa], P_s the supply's highest pressure", rf_names[vr], value / 1e6, low_text,
             highest / 1e6);
  return RF_ERROR;
}

/* The initial state of the initial.* parameters (HydraulicSystem.experiment_state). */
static int initial_state(rf_instance* inst) {
  double z[RF_N_Z], d[RF_N_ACT], p_cap[RF_N_ACT], residual = 0, scale = 1, hi = 0, rest = 0;
  double strokes[3 * RF_N_STROKES];   /* lengths x, then the strokes' lo, hi (m) */
  const double *x = strokes, *lo = strokes + RF_N_STROKES, *up = strokes + 2 * RF_N_STROKES;
  char where[512];
  int i, status;
  describe_q0(inst, where, sizeof where);
  status = rf_model_initial(inst->v.q0, inst->v.qdot0, inst->v.pcap0, inst->v.prod0,
                            &inst->v.ps0, inst->v.p, z, d, p_cap, &residual, &scale, &hi,
                            &rest, strokes);
  if (status != 0 || !rf_all_finite(z, RF_N_Z) || !rf_all_finite(d, RF_N_ACT)
      || !rf_all_finite(x, RF_N_STROKES) || !isfinite(residual)) {
    rf_message(inst, RF_ERROR, "the initial configuration (%s) is singular or unreachable: "
               "its kinematics is not finite", where);
    return RF_ERROR;
  }
  if (!RF_GIVEN && residual > RF_EQUILIBRIUM_TOL * scale) {
    rf_message(inst, RF_ERROR, "the initial configuration (%s) is not a static equilibrium: "
               "the cylinders cannot hold the unactuated coordinates (residual %.3g N m)",
               where, residual);
    return RF_ERROR;
  }
  for (i = 0; i < RF_N_ACT; ++i) {
    if (check_pressure(inst, RF_VR_PROD0 + i, inst->v.prod0[i], 0, "0", hi) != RF_OK)
      return RF_ERROR;
    if (RF_GIVEN) {
      if (check_pressure(inst, RF_VR_PCAP0 + i, inst->v.pcap0[i], 0, "0", hi) != RF_OK)
        return RF_ERROR;
    } else if (!(p_cap[i] > 0 && p_cap[i] <= hi)) {
      rf_message(inst, RF_ERROR, "inconsistent initial state: holding cylinder '%s' at rest "
                 "(%s) needs a cap pressure of %.4g MPa, outside (0, P_s = %.4g MPa]; change "
                 "%s or the initial angles", rf_actuator_names[i], where, p_cap[i] / 1e6,
                 hi / 1e6, rf_names[RF_VR_PROD0 + i]);
      return RF_ERROR;
    }
  }
  /* every cylinder inside its stroke: a rack's at x = r psi + x_0, a two-cylinder slew's
     at d_k(psi) (plant/rest.py check_lengths); a swing motor has none */
  for (i = 0; i < RF_N_STROKES; ++i)
    if (!(x[i] >= lo[i] && x[i] <= up[i])) {
      rf_message(inst, RF_ERROR, "inconsistent initial state: %s %.6g m (%s) lies outside "
                 "its stroke [%.6g, %.6g] m", rf_stroke_text[i], x[i], where, lo[i], up[i]);
      return RF_ERROR;
    }
  if (RF_HAS_PS) {
    if (!inst->v.ps0_set) z[RF_N_Z - 1] = rest;    /* the pressure with the valves closed */
    else if (check_pressure(inst, RF_VR_PS0, inst->v.ps0, inst->v.p[RF_P_TANK] * (1 - 1e-15),
                            "tank_pressure", hi) != RF_OK)
      return RF_ERROR;
    if (!isfinite(z[RF_N_Z - 1])) {
      rf_message(inst, RF_ERROR, "the supply's pressure at rest is not finite for these "
                 "parameters");
      return RF_ERROR;
    }
  }
  memcpy(inst->v.z, z, sizeof z);
  inst->v.z_ready = 1;
  inst->v.carry_ok = 0;
  rf_invalidate(inst);
  return RF_OK;
}

int rf_ensure_state(rf_instance* inst) {
  return inst->v.z_ready ? RF_OK : initial_state(inst);
}
