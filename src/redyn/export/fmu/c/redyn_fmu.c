/* redyn_fmu.c: the core of a redyn FMU, shared by the FMI 2.0 and 3.0 layers.
 *
 * Values are set and got by value reference (the layout of redyn_fmu_model.h); every
 * value the model would reject is refused here with a message naming the variable, as
 * redyn's HydraulicSystem.parameter_vector and .equilibrium refuse it, and the call
 * returns RF_ERROR: nothing is computed from an inadmissible value, no NaN leaves.
 *
 * The initial state is redyn.simulate's (HydraulicSystem.experiment_state): rest at the
 * joint angles initial.q_* with rod-side pressures initial.p_rod_*, the cap-side
 * pressures from the static balance A1 P1 - A2 P2 = f, J^T f = G; or (RF_GIVEN) both
 * chamber pressures and the joint velocities initial.qdot_* given; spools closed; a
 * supply whose pressure is a state (RF_HAS_PS) at initial.p_supply, or, if that is not
 * set, at its pressure with every valve closed. Co-simulation steps integrate eq. 33 with
 * the inputs held by redyn's BDF, carried from one step to the next in the instance
 * (rf_model_carried_step: history re-based on each new input, restarted only where a step
 * does not start where the last ended); model exchange gives the
 * right-hand side, and directional derivatives from its exact Jacobian. A swing brake
 * is switched by redyn_brake.c (within doStep; model exchange's event indicators).
 */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "redyn_fmu.h"

#define IN_RANGE(vr, first, n) ((vr) >= (unsigned)(first) && (vr) < (unsigned)(first) + (unsigned)(n))
#define N_ROWS (RF_N_Z + RF_N_Y)   /* rows of the Jacobian: zdot, y; columns: z, u */

/* Parameter k may take exactly the values of its declared range [min, max]. */
static int admissible(int k, double v) {
  return isfinite(v) && v >= rf_p_min[k] && v <= rf_p_max[k];
}

static const char* name_of(unsigned vr) {
  return vr < RF_N_VR ? rf_names[vr] : "(unknown)";
}

static int all_finite(const double* x, int n) {
  int i;
  for (i = 0; i < n; ++i) if (!isfinite(x[i])) return 0;
  return 1;
}

static void invalidate(rf_instance* inst) {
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

/* ---------------------------------------------------------------- checks of the model */

/* The rules between parameters (initial.py margins, hydraulics.rules.check_values). */
static int check_parameters(rf_instance* inst) {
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
  char where[512];
  int i, status;
  describe_q0(inst, where, sizeof where);
  status = rf_model_initial(inst->v.q0, inst->v.qdot0, inst->v.pcap0, inst->v.prod0,
                            &inst->v.ps0, inst->v.p, z, d, p_cap, &residual, &scale, &hi,
                            &rest);
  if (status != 0 || !all_finite(z, RF_N_Z) || !all_finite(d, RF_N_ACT)
      || !isfinite(residual)) {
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
    if (!(d[i] >= rf_d_min[i] && d[i] <= rf_d_max[i])) {
      rf_message(inst, RF_ERROR, "inconsistent initial state: cylinder '%s' length %.6g m "
                 "(%s) lies outside its stroke [%.6g, %.6g] m", rf_actuator_names[i], d[i],
                 where, rf_d_min[i], rf_d_max[i]);
      return RF_ERROR;
    }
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
  invalidate(inst);
  return RF_OK;
}

static int ensure_state(rf_instance* inst) {
  return inst->v.z_ready ? RF_OK : initial_state(inst);
}

static int ensure_outputs(rf_instance* inst) {
  if (ensure_state(inst) != RF_OK) return RF_ERROR;
  if (!inst->v.have_y) {
    if (rf_model_outputs(inst->v.z, inst->v.u, inst->v.p, inst->v.y) != 0
        || !all_finite(inst->v.y, RF_N_Y)) {
      rf_message(inst, RF_ERROR, "the outputs are not finite at t = %.9g s: the state is "
                 "beyond the mechanism's reach (a singular or unreachable configuration)",
                 inst->v.time);
      return RF_ERROR;
    }
    inst->v.have_y = 1;
  }
  return RF_OK;
}

static int ensure_derivatives(rf_instance* inst) {
  if (ensure_state(inst) != RF_OK || check_parameters(inst) != RF_OK) return RF_ERROR;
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

static int ensure_jacobian(rf_instance* inst) {
  if (ensure_state(inst) != RF_OK || check_parameters(inst) != RF_OK) return RF_ERROR;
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

/* -------------------------------------------------------------------- life cycle */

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
  if (check_parameters(inst) != RF_OK || ensure_state(inst) != RF_OK) return RF_ERROR;
  rf_brake_start(inst);            /* the swing brake engaged at rest (redyn_brake.c) */
  inst->v.phase = RF_RUNNING;
  return RF_OK;
}

/* -------------------------------------------------------------------- get and set */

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
      if (ensure_state(inst) != RF_OK) return RF_ERROR;
      *value = inst->v.z[RF_N_Z - 1];
    } else *value = inst->v.ps0;
  }
  else if (RF_HAS_RTOL && vr == RF_VR_RTOL) *value = inst->v.rtol;
  else if (RF_BRAKE && vr == RF_VR_BRAKE) {
    if (ensure_state(inst) != RF_OK) return RF_ERROR;
    *value = rf_brake_state(inst);
    if (!isfinite(*value)) {
      rf_message(inst, RF_ERROR, "the swing brake's state cannot be evaluated at t = %.9g s",
                 inst->v.time);
      return RF_ERROR;
    }
  }
  else if (RF_BRAKE && IN_RANGE(vr, RF_VR_EVENTS, RF_N_EVENT_VARS)) {
    double e[3];   /* FMI 3.0's event indicator variables */
    if (ensure_state(inst) != RF_OK || rf_brake_indicators(inst, e) != RF_OK) return RF_ERROR;
    *value = e[vr - RF_VR_EVENTS];
  }
  else if (IN_RANGE(vr, RF_VR_Y, RF_N_Y)) {
    if (ensure_outputs(inst) != RF_OK) return RF_ERROR;
    *value = inst->v.y[vr - RF_VR_Y];
  } else if (IN_RANGE(vr, RF_VR_Z, RF_N_Z)) {
    if (ensure_state(inst) != RF_OK) return RF_ERROR;
    *value = inst->v.z[vr - RF_VR_Z];
  } else if (IN_RANGE(vr, RF_VR_DZ, RF_N_Z)) {
    int status = ensure_derivatives(inst);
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
             "%.17g)", name_of(vr), need, value, keep);
  return RF_ERROR;
}

static int fixed_after_initialization(rf_instance* inst, unsigned vr) {
  if (inst->v.phase < RF_RUNNING) return 0;
  rf_message(inst, RF_ERROR, "'%s' is a fixed parameter (the initial state): set it before "
             "the end of initialization", name_of(vr));
  return 1;
}

int rf_set(rf_instance* inst, unsigned vr, double value) {
  if (IN_RANGE(vr, RF_VR_U, RF_N_U)) {
    if (!isfinite(value)) {
      rf_message(inst, RF_ERROR, "input '%s' must be a finite voltage, got %g", name_of(vr),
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
      rf_message(inst, RF_ERROR, "'%s' cannot be set: it is %s", name_of(vr),
                 vr == RF_VR_TIME ? "the time" : IN_RANGE(vr, RF_VR_Y, RF_N_Y) ? "an output"
                 : IN_RANGE(vr, RF_VR_Z, RF_N_Z) ? "a state, calculated from the initial.* "
                 "parameters" : "a state derivative");
    else
      rf_message(inst, RF_ERROR, "no variable has the value reference %u", vr);
    return RF_ERROR;
  }
  invalidate(inst);
  return RF_OK;
}

/* -------------------------------------------------------------------- model exchange */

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
  if (!all_finite(x, RF_N_Z)) {
    rf_message(inst, RF_ERROR, "the continuous states set at t = %.9g s are not finite",
               inst->v.time);
    return RF_ERROR;
  }
  memcpy(inst->v.z, x, sizeof inst->v.z);
  inst->v.z_ready = 1;
  inst->v.carry_ok = 0;
  invalidate(inst);
  return RF_OK;
}

int rf_get_states(rf_instance* inst, double* x, size_t n) {
  if (check_size(inst, n, RF_N_Z, "continuous states") != RF_OK
      || ensure_state(inst) != RF_OK) return RF_ERROR;
  memcpy(x, inst->v.z, sizeof inst->v.z);
  return RF_OK;
}

int rf_get_derivatives(rf_instance* inst, double* dx, size_t n) {
  int status;
  if (check_size(inst, n, RF_N_Z, "state derivatives") != RF_OK) return RF_ERROR;
  if ((status = ensure_derivatives(inst)) != RF_OK) return status;
  memcpy(dx, inst->v.zdot, sizeof inst->v.zdot);
  return RF_OK;
}

int rf_get_nominals(rf_instance* inst, double* x, size_t n) {
  if (check_size(inst, n, RF_N_Z, "nominals") != RF_OK) return RF_ERROR;
  memcpy(x, rf_z_nominal, sizeof rf_z_nominal);
  return RF_OK;
}

/* -------------------------------------------------------------------- co-simulation */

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
  if (check_parameters(inst) != RF_OK || ensure_state(inst) != RF_OK) return RF_ERROR;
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
    invalidate(inst);
    return RF_DISCARD;
  }
  inst->v.time = t + h;
  inst->v.carry_ok = 1;
  invalidate(inst);
  return RF_OK;
}

/* -------------------------------------------------------------------- derivatives */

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
                 "derivatives and outputs are)", name_of(unknowns[i]));
      return RF_ERROR;
    }
  for (j = 0; j < n_known; ++j)
    if (column_of(knowns[j]) < 0) {
      rf_message(inst, RF_ERROR, "derivatives: '%s' is not a known of the Jacobian (states "
                 "and inputs are)", name_of(knowns[j]));
      return RF_ERROR;
    }
  if (ensure_jacobian(inst) != RF_OK) return RF_ERROR;
  for (i = 0; i < (adjoint ? n_known : n_unknown); ++i) out[i] = 0;
  for (i = 0; i < n_unknown; ++i)
    for (j = 0; j < n_known; ++j) {
      double a = inst->v.jac[row_of(unknowns[i]) + N_ROWS * column_of(knowns[j])];
      if (adjoint) out[j] += a * seed[i];
      else out[i] += a * seed[j];
    }
  return RF_OK;
}

/* -------------------------------------------------------------------- FMU states */

#define TAG_SIZE 64   /* RF_TOKEN, zero-padded */

size_t rf_serialized_size(void) {
  return TAG_SIZE + sizeof(rf_values);
}

void rf_serialize(const rf_values* state, unsigned char* bytes) {
  memset(bytes, 0, TAG_SIZE);
  strncpy((char*)bytes, RF_TOKEN, TAG_SIZE - 1);
  memcpy(bytes + TAG_SIZE, state, sizeof *state);
}

int rf_deserialize(rf_instance* inst, const unsigned char* bytes, size_t size, rf_values* state) {
  char tag[TAG_SIZE];
  memset(tag, 0, TAG_SIZE);
  strncpy(tag, RF_TOKEN, TAG_SIZE - 1);
  if (size != rf_serialized_size() || memcmp(bytes, tag, TAG_SIZE) != 0) {
    rf_message(inst, RF_ERROR, "the serialized FMU state (%u bytes) was not written by this "
               "FMU (%s, %u bytes)", (unsigned)size, RF_MODEL_NAME,
               (unsigned)rf_serialized_size());
    return RF_ERROR;
  }
  memcpy(state, bytes + TAG_SIZE, sizeof *state);
  return RF_OK;
}
