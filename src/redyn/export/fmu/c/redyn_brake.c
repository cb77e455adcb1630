/* redyn_brake.c: the swing brake switched inside a co-simulation step (RF_BRAKE).
 *
 * The rule is redyn.simulate's (plant/brake_events.py), checked at each communication
 * point as simulate checks it at each output sample: not engaged -> engaged when the
 * swing's spool |x_v| <= x_r (brake_release) and |slew speed| <= brake_engage_speed or
 * the speed changed sign since the step's start, if after the lock's plastic impulse
 * (speed to zero, z += -speed/g dz/dlambda) the torque needed to hold is at most
 * RF_ENGAGE_MARGIN T_b; engaged -> released when |x_v| > x_r, -> slipping when the torque
 * needed exceeds T_b. The rule is checked at the step's start too, with the step's input:
 * simulate's sample t_k sees the held input's new value, so a command that leaves the
 * threshold at a communication point switches there (checked at the step's end alone,
 * with the old input, the release came at t_k + 7.6e-8 s, the bisection's last bracket:
 * 1.1e-8 rad on tests/data/slewing_rack.toml's cycle at any rtol). A switch found at the
 * step's end is located by bisection to RF_BRAKE_TOL s, each trial integrated afresh from
 * the bracket's start; the step goes on from the switch with the new state (the parameter
 * brake_locked) and the BDF restarted there. A master that sets brake_locked itself fixes the state for the run (as
 * simulate(parameters={"<drive>.brake_locked": b}) does).
 */
#include <math.h>
#include <string.h>

#include "redyn_core.h"

#if RF_BRAKE
#define N_SIG (4 + RF_N_Z)      /* x_v, speed (rad/s), needed (N m), gain, impulse (RF_N_Z) */
enum { NONE = 0, ENGAGE = 1, RELEASE = 2, SLIP = 3 };
static const char* const what_text[] = {"", "engaged", "released", "slipping"};
#define MAX_SWITCHES 8          /* per step: more means a chattering rule (an error) */

static int signals(const rf_instance* inst, const double z[], int locked, double s[N_SIG]) {
  double p[RF_N_P];
  memcpy(p, inst->v.p, sizeof p);
  p[RF_P_BRAKE_LOCKED] = locked;
  return rf_model_brake(z, inst->v.u, p, s);
}

/* z after the lock's plastic impulse: the slew speed to zero, as momentum requires. */
static void impulse(const double z[], const double s[N_SIG], double out[RF_N_Z]) {
  int i;
  for (i = 0; i < RF_N_Z; ++i) out[i] = z[i] - s[1] / s[3] * s[4 + i];
  out[RF_BRAKE_V_ROW] = 0.0;
}

/* The switch at z from the brake's state now (ref: the slew speed at the bracket's start),
 * the speed at z in *speed; -1 where the signals are not finite (no switch, as simulate). */
static int rule(const rf_instance* inst, const double z[], double ref, double* speed) {
  double s[N_SIG], held[N_SIG], zi[RF_N_Z];
  const double* p = inst->v.p;
  int locked = p[RF_P_BRAKE_LOCKED] != 0, inside;
  if (signals(inst, z, locked, s) != 0) return -1;
  *speed = s[1];
  inside = fabs(s[0]) <= p[RF_P_BRAKE_RELEASE];
  if (locked) return !inside ? RELEASE : fabs(s[2]) > p[RF_P_BRAKE_TORQUE] ? SLIP : NONE;
  if (inside && (fabs(s[1]) <= p[RF_P_BRAKE_SPEED] || s[1] * ref < 0)) {
    impulse(z, s, zi);
    if (signals(inst, zi, 1, held) == 0 && fabs(held[2]) <= RF_ENGAGE_MARGIN * p[RF_P_BRAKE_TORQUE])
      return ENGAGE;
  }
  return NONE;
}

static void apply(rf_instance* inst, double t, double z[], int what) {
  double s[N_SIG];
  if (what == ENGAGE && signals(inst, z, 0, s) == 0) impulse(z, s, z);
  inst->v.p[RF_P_BRAKE_LOCKED] = what == ENGAGE;
  inst->v.brake_switches += 1;
  inst->v.brake_last = t;
  rf_message(inst, RF_OK, "swing brake %s at t = %.12g s", what_text[what], t);
}

/* The rule at the run's start (the end of initialization): engaged at rest. */
void rf_brake_start(rf_instance* inst) {
  double w;
  int what;
  if (inst->v.brake_fixed || inst->v.brake_started) return;
  inst->v.brake_started = 1;
  if ((what = rule(inst, inst->v.z, 0.0, &w)) > 0) {
    apply(inst, inst->v.time, inst->v.z, what);
    rf_invalidate(inst);
    inst->v.carry_ok = 0;
  }
}

/* z advanced from t by h with the brake switching; 0 or the BDF's failure code. */
int rf_brake_step(rf_instance* inst, double t, double h, int restart) {
  double za[RF_N_Z], zb[RF_N_Z], zm[RF_N_Z], zlo[RF_N_Z], a = t, end = t + h, ref = 0, w = 0;
  double lo, hi, mid, ref_lo, w_m;
  double* z = inst->v.z;
  int what, code, k, wm;
  if (inst->v.brake_fixed) return rf_model_carried_step(inst->v.carry, restart, t, z, inst->v.u,
                                                         inst->v.p, h, inst->v.rtol, RF_MAX_STEPS);
  if (!inst->v.brake_started) rf_brake_start(inst), restart = 1;
  memcpy(za, z, sizeof za);
  if ((what = rule(inst, za, 0.0, &ref)) > 0) {   /* at t, by the step's input */
    apply(inst, a, za, what);
    restart = 1;
    what = rule(inst, za, 0.0, &ref);
  }
  if (what < 0) ref = za[RF_BRAKE_V_ROW];
  for (k = 0; k <= MAX_SWITCHES; ++k) {
    memcpy(zb, za, sizeof zb);
    code = rf_model_carried_step(inst->v.carry, restart, a, zb, inst->v.u, inst->v.p, end - a,
                                 inst->v.rtol, RF_MAX_STEPS);
    if (code != 0) return code;
    what = rule(inst, zb, ref, &w);
    if (what <= 0 || k == MAX_SWITCHES) break;
    lo = a, hi = end, ref_lo = ref;            /* bisection: no switch at lo, one at hi */
    memcpy(zlo, za, sizeof zlo);
    while (hi - lo > RF_BRAKE_TOL) {
      mid = 0.5 * (lo + hi);
      memcpy(zm, zlo, sizeof zm);
      code = rf_model_carried_step(inst->v.carry, 1, lo, zm, inst->v.u, inst->v.p, mid - lo,
                                   inst->v.rtol, RF_MAX_STEPS);
      if (code != 0) return code;
      wm = rule(inst, zm, ref_lo, &w_m);
      if (wm > 0) hi = mid, what = wm, memcpy(zb, zm, sizeof zb);
      else {
        lo = mid, memcpy(zlo, zm, sizeof zlo);
        if (wm == 0) ref_lo = w_m;
      }
    }
    apply(inst, hi, zb, what);
    a = hi, restart = 1;
    memcpy(za, zb, sizeof za);
    if (rule(inst, za, 0.0, &ref) < 0) ref = za[RF_BRAKE_V_ROW];
    if (end - a <= RF_BRAKE_TOL * 1e-3) {      /* the switch at the step's end: the */
      inst->v.brake_restart = 1;               /* next step begins afresh from it */
      break;
    }
  }
  memcpy(z, zb, sizeof zb);
  return 0;
}
/* The brake's state as BRAKE_STATES codes it: 1 engaged, else 0 released with the spool
 * beyond its threshold, else 2 slipping. */
double rf_brake_state(rf_instance* inst) {
  double s[N_SIG];
  if (inst->v.p[RF_P_BRAKE_LOCKED] != 0) return 1;
  if (signals(inst, inst->v.z, 0, s) != 0) return NAN;
  return fabs(s[0]) > inst->v.p[RF_P_BRAKE_RELEASE] ? 0 : 2;
}

/* Model exchange: the rule's continuous crossings (RF_N_EVENTS = 3), each changing sign
 * where a condition of the rule does. Not engaged: x_r - |x_v|, omega_e - |speed|,
 * margin T_b - |needed after the impulse|; engaged: x_r - |x_v|, T_b - |needed|, 1. */
int rf_brake_indicators(rf_instance* inst, double e[]) {
  double s[N_SIG], held[N_SIG], zi[RF_N_Z];
  const double* p = inst->v.p;
  int locked = p[RF_P_BRAKE_LOCKED] != 0;
  e[0] = e[1] = e[2] = 1.0;
  if (inst->v.brake_fixed) return RF_OK;
  if (signals(inst, inst->v.z, locked, s) != 0) {
    rf_message(inst, RF_ERROR, "the swing brake's event indicators are not finite at t = "
               "%.9g s: a singular or unreachable configuration", inst->v.time);
    return RF_ERROR;
  }
  e[0] = p[RF_P_BRAKE_RELEASE] - fabs(s[0]);
  if (locked) {
    e[1] = p[RF_P_BRAKE_TORQUE] - fabs(s[2]);
    return RF_OK;
  }
  e[1] = p[RF_P_BRAKE_SPEED] - fabs(s[1]);
  impulse(inst->v.z, s, zi);
  e[2] = signals(inst, zi, 1, held) == 0 ? RF_ENGAGE_MARGIN * p[RF_P_BRAKE_TORQUE] - fabs(held[2])
                                         : -1.0;
  return RF_OK;
}

/* Model exchange, event mode: the rule at the state now (the continuous crossings stand
 * for the sampled sign change); *changed: the brake switched (engaging also moved z). */
int rf_brake_event(rf_instance* inst, int* changed) {
  double w;
  int what;
  *changed = 0;
  if (inst->v.brake_fixed) return RF_OK;
  if ((what = rule(inst, inst->v.z, 0.0, &w)) > 0) {
    apply(inst, inst->v.time, inst->v.z, what);
    rf_invalidate(inst);
    *changed = 1;
  }
  return RF_OK;
}
#else
void rf_brake_start(rf_instance* inst) { (void)inst; }
double rf_brake_state(rf_instance* inst) { (void)inst; return 0; }
int rf_brake_indicators(rf_instance* inst, double e[]) { (void)inst, (void)e; return RF_OK; }
int rf_brake_event(rf_instance* inst, int* changed) { (void)inst; *changed = 0; return RF_OK; }

int rf_brake_step(rf_instance* inst, double t, double h, int restart) {
  return rf_model_carried_step(inst->v.carry, restart, t, inst->v.z, inst->v.u, inst->v.p, h,
                               inst->v.rtol, RF_MAX_STEPS);
}
#endif
