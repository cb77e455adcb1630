/* redyn_values.c: get and set by value reference (the layout of redyn_fmu_model.h).
 *
 * Getting an output, a state or a derivative evaluates the model at the instance's values
 * (cached, redyn_fmu.c); a value of initial.* p_supply not set is the supply's pressure at
 * rest. Setting refuses every value the model would reject (a parameter outside its
 * declared range, a non-finite input, a pressure <= 0, an initial value after the end of
 * initialization) with a message naming the variable; the instance keeps its value.
 */
#include <math.h>

#include "redyn_core.h"

/* Parameter k may take exactly the values of its declared range [min, max]. */
static int admissible(int k, double v) {
  return isfinite(v) && v >= rf_p_min[k] && v <= rf_p_max[k];
}

int rf_get(rf_instance* inst, unsigned vr, double* value) {
  if (vr == RF_VR_TIME) *value = inst->v.time;
  else if (IN_RANGE(vr, RF_VR_U, RF_N_U)) *value = inst->v.u[vr - RF_VR_U];
  else if (IN_RANGE(vr, RF_VR_P, RF_N_P)) *value = inst->v.p[vr - RF_VR_P];
  else if (IN_RANGE(vr, RF_VR_Q0, RF_N_Q)) *value = inst->v.q0[vr - RF_VR_Q0];
  else if (RF_GIVEN && IN_RANGE(vr, RF_VR_QDOT0, RF_N_Q)) *value = inst->v.qdot0[vr - RF_VR_QDOT0];
  else if (RF_GIVEN && IN_RANGE(vr, RF_VR_PCAP0, RF_N_ACT)) *value = inst->v.pcap0[vr - RF_VR_PCAP0];
  else if (IN_RANGE(vr, RF_VR_PROD0, RF_N_ACT)) *value = inst->v.prod0[vr - RF_VR_PROD0];
  else if (RF_HAS_PS && vr == RF_VR_PS0) {
    if (!inst->v.ps0_set) {            /* the pressure at rest, for the parameters now */
      if (rf_ensure_state(inst) != RF_OK) return RF_ERROR;
      *value = inst->v.z[RF_N_Z - 1];
    } else *value = inst->v.ps0;
  }
  else if (RF_HAS_RTOL && vr == RF_VR_RTOL) *value = inst->v.rtol;
  else if (RF_BRAKE && vr == RF_VR_BRAKE) {
    if (rf_ensure_state(inst) != RF_OK) return RF_ERROR;
    *value = rf_brake_state(inst);
    if (!isfinite(*value)) {
      rf_message(inst, RF_ERROR, "the swing brake's state cannot be evaluated at t = %.9g s",
                 inst->v.time);
      return RF_ERROR;
    }
  }
  else if (RF_BRAKE && IN_RANGE(vr, RF_VR_EVENTS, RF_N_EVENT_VARS)) {
    double e[3];   /* FMI 3.0's event indicator variables */
    if (rf_ensure_state(inst) != RF_OK || rf_brake_indicators(inst, e) != RF_OK) return RF_ERROR;
    *value = e[vr - RF_VR_EVENTS];
  }
  else if (IN_RANGE(vr, RF_VR_Y, RF_N_Y)) {
    if (rf_ensure_outputs(inst) != RF_OK) return RF_ERROR;
    *value = inst->v.y[vr - RF_VR_Y];
  } else if (IN_RANGE(vr, RF_VR_Z, RF_N_Z)) {
    if (rf_ensure_state(inst) != RF_OK) return RF_ERROR;
    *value = inst->v.z[vr - RF_VR_Z];
  } else if (IN_RANGE(vr, RF_VR_DZ, RF_N_Z)) {
    int status = rf_ensure_derivatives(inst);
    if (status != RF_OK) return status;
    *value = inst->v.zdot[vr - RF_VR_DZ];
  } else {
    rf_message(inst, RF_ERROR, "no variable has the value reference %u", vr);
    return RF_ERROR;
  }
  return RF_OK;
}

static int refuse(rf_instance* inst, unsigned vr, double value, const char* need, double keep) {
  rf_message(inst, RF_ERROR, "parameter '%s' must be finite and %s, got %.17g (it keeps "
             "%.17g)", rf_name_of(vr), need, value, keep);
  return RF_ERROR;
}

static int fixed_after_initialization(rf_instance* inst, unsigned vr) {
  if (inst->v.phase < RF_RUNNING) return 0;
  rf_message(inst, RF_ERROR, "'%s' is a fixed parameter (the initial state): set it before "
             "the end of initialization", rf_name_of(vr));
  return 1;
}

int rf_set(rf_instance* inst, unsigned vr, double value) {
  if (IN_RANGE(vr, RF_VR_U, RF_N_U)) {
    if (!isfinite(value)) {
      rf_message(inst, RF_ERROR, "input '%s' must be a finite voltage, got %g", rf_name_of(vr),
                 value);
      return RF_ERROR;
    }
    inst->v.u[vr - RF_VR_U] = value;
  } else if (IN_RANGE(vr, RF_VR_P, RF_N_P)) {
    int k = (int)(vr - RF_VR_P);
    if (!admissible(k, value))
      return refuse(inst, vr, value, rf_p_need[k], inst->v.p[k]);
    inst->v.p[k] = value;
    inst->v.p_checked = 0;
    if (RF_BRAKE && k == RF_P_BRAKE_LOCKED) inst->v.brake_fixed = 1;  /* the master's state */
    if (inst->v.phase < RF_RUNNING) inst->v.z_ready = 0;   /* the initial state follows p */
  } else if (IN_RANGE(vr, RF_VR_Q0, RF_N_Q)) {
    if (fixed_after_initialization(inst, vr)) return RF_ERROR;
    if (!isfinite(value)) return refuse(inst, vr, value, "an angle in rad",
                                        inst->v.q0[vr - RF_VR_Q0]);
    inst->v.q0[vr - RF_VR_Q0] = value;
    inst->v.z_ready = 0;
  } else if (RF_GIVEN && IN_RANGE(vr, RF_VR_QDOT0, RF_N_Q)) {
    if (fixed_after_initialization(inst, vr)) return RF_ERROR;
    if (!isfinite(value)) return refuse(inst, vr, value, "a velocity in rad/s",
                                        inst->v.qdot0[vr - RF_VR_QDOT0]);
    inst->v.qdot0[vr - RF_VR_QDOT0] = value;
    inst->v.z_ready = 0;
  } else if (IN_RANGE(vr, RF_VR_PROD0, RF_N_ACT) || (RF_GIVEN && IN_RANGE(vr, RF_VR_PCAP0, RF_N_ACT))
             || (RF_HAS_PS && vr == RF_VR_PS0)) {
    double* slot = IN_RANGE(vr, RF_VR_PROD0, RF_N_ACT) ? &inst->v.prod0[vr - RF_VR_PROD0]
                   : vr == RF_VR_PS0 ? &inst->v.ps0 : &inst->v.pcap0[vr - RF_VR_PCAP0];
    if (fixed_after_initialization(inst, vr)) return RF_ERROR;
    if (!(isfinite(value) && value > 0))
      return refuse(inst, vr, value, "> 0 Pa (absolute)", *slot);
    *slot = value;
    if (vr == RF_VR_PS0) inst->v.ps0_set = 1;
    inst->v.z_ready = 0;
  } else if (RF_HAS_RTOL && vr == RF_VR_RTOL) {
    if (!(value >= RF_MIN_RTOL && value <= RF_MAX_RTOL))
      return refuse(inst, vr, value, "in [2.2e-14, 1)", inst->v.rtol);
    inst->v.rtol = value;
    inst->v.rtol_set = 1;
  } else {
    if (vr < RF_N_VR)
      rf_message(inst, RF_ERROR, "'%s' cannot be set: it is %s", rf_name_of(vr),
                 vr == RF_VR_TIME ? "the time" : IN_RANGE(vr, RF_VR_Y, RF_N_Y) ? "an output"
                 : IN_RANGE(vr, RF_VR_Z, RF_N_Z) ? "a state, calculated from the initial.* "
                 "parameters" : "a state derivative");
    else
      rf_message(inst, RF_ERROR, "no variable has the value reference %u", vr);
    return RF_ERROR;
  }
  rf_invalidate(inst);
  return RF_OK;
}
