/* redyn: a variable-order BDF integrator for stiff ODEs y' = f(t, y), in plain C (libm).
 *
 * The method is the quasi-constant step-size NDF/BDF of orders 1-5 of Shampine and
 * Reichelt (MATLAB's ode15s), in the form of SciPy's scipy.integrate.BDF, ported line by
 * line: the backward-difference array D, step changes by the matrices R and U, Newton
 * iterations on an LU of I - c J reused across steps, J refreshed only when the Newton
 * iteration fails, error control in the RMS norm of e / (atol + rtol |y|), dense output
 * at the requested times from the interpolating polynomial of each step.
 *
 * One change is optional: newton_tol > 0 replaces SciPy's Newton tolerance (the Newton
 * iteration still runs until its measured rate of convergence says it has converged, so a
 * stale Jacobian is always found out). With newton_tol <= 0 bdf_solve takes the same
 * steps as SciPy's.
 *
 * Carried across calls (bdf_memory with carry, for sampled-data loops: one call per
 * control period, the input held in f's parameters): the history, order, step size and
 * Jacobian go on from one call to the next; a new input re-bases the history
 * (bdf_rebase, on a new f or on the caller's jump of f); the steps of a call are made
 * equal and end on its output time, every step size chosen tiles the call's span (span/k)
 * and a step already of that size leaves the history and the LU as they are; the Newton
 * iteration judges its first iterate by the last rate of convergence measured on the same LU
 * (as CVODES does), else SciPy's rule.
 *
 * No allocation: the caller passes a workspace of BDF_WORK_SIZE(n) doubles and n ints.
 * Matrices are dense, column-major (as CasADi writes them); the LU is lu.c's, which must
 * precede this file. Everything is static: the text is included in the C that uses it
 * (redyn's compiled simulator and closed loops, the exported model).
 */
#include <float.h>
#include <math.h>
#include <string.h>

/* BDF_N, where the file that includes this one defines it, is the number of states as a
 * compile-time constant (the short loops over the states unrolled); else each problem's. */
#ifdef BDF_N
#define BDF_DIM(n) (BDF_N)
#else
#define BDF_DIM(n) (n)
#endif

#define BDF_MAX_ORDER 5
#define BDF_NEWTON_MAXITER 4
#define BDF_MIN_FACTOR 0.2
#define BDF_MAX_FACTOR 10.0

/* f(data, t, y, out): 0 on success; out is f (n) or the Jacobian (n*n, column-major). */
typedef int (*bdf_function)(void* data, double t, const double* y, double* out);

enum { BDF_OK = 0, BDF_TOO_MANY_STEPS = 1, BDF_STEP_TOO_SMALL = 2, BDF_NOT_FINITE = 3,
       BDF_BAD_INPUT = 4 };

typedef struct {
  double rtol;          /* relative tolerance */
  const double* atol;   /* absolute tolerances (n) */
  double first_step;    /* <= 0: chosen automatically */
  double max_step;      /* <= 0: unbounded */
  long max_steps;       /* most steps between two output times (<= 0: unbounded) */
  double newton_tol;    /* <= 0: SciPy's max(10 eps / rtol, min(0.03, sqrt(rtol))) */
} bdf_options;

/* Counters (doubles so that they pass as one array): steps, f and Jacobian evaluations,
 * LU factorizations, rejected steps (error test, Newton), then where it stopped:
 * t, h, order; last, the evaluations of a carried integration's jump function (the rows
 * of f that depend on a new held input, bdf_rebase). */
enum { BDF_STAT_STEPS, BDF_STAT_NFEV, BDF_STAT_NJEV, BDF_STAT_NLU, BDF_STAT_ERROR_FAILS,
       BDF_STAT_NEWTON_FAILS, BDF_STAT_T, BDF_STAT_H, BDF_STAT_ORDER, BDF_STAT_NJUMP,
       BDF_N_STATS };

/* Doubles of workspace for n states. */
#define BDF_WORK_SIZE(n) ((2 * BDF_MAX_ORDER + 4) * (n) + 2 * (n) * (n) + 8 * (n))

typedef struct {
  int n;
  bdf_function f, jac;
  void* data;
  double* stats;
} bdf_problem;

static int bdf_finite(long n, const double* x) {
  for (long i = 0; i < n; ++i)
    if (!(x[i] - x[i] == 0)) return 0;
  return 1;
}

static int bdf_eval_f(const bdf_problem* P, double t, const double* y, double* out) {
  P->stats[BDF_STAT_NFEV] += 1;
  return P->f(P->data, t, y, out) == 0 && bdf_finite(BDF_DIM(P->n), out);
}

static int bdf_eval_jac(const bdf_problem* P, double t, const double* y, double* J) {
  P->stats[BDF_STAT_NJEV] += 1;
  return P->jac(P->data, t, y, J) == 0 && bdf_finite(BDF_DIM(P->n) * BDF_DIM(P->n), J);
}

/* RMS norm of x / scale. */
static double bdf_rms(int n, const double* x, const double* scale) {
  double s = 0;
  for (int i = 0; i < n; ++i) {
    double r = x[i] / scale[i];
    s += r * r;
  }
  return sqrt(s / n);
}

/* R(order, factor): (order+1)^2, row-major; cumulative products of the rows of M. */
static void bdf_compute_R(int order, double factor, double R[][BDF_MAX_ORDER + 1]) {
  for (int j = 0; j <= order; ++j) R[0][j] = 1;
  for (int i = 1; i <= order; ++i)
    for (int j = 0; j <= order; ++j)
      R[i][j] = R[i - 1][j] * (j == 0 ? 0.0 : (i - 1 - factor * j) / i);
}

/* D[:order+1] <- (R U)^T D[:order+1] for a step size changed by factor; D is followed by
 * BDF_MAX_ORDER + 1 scratch rows of n (bdf_memory's D block). */
static void bdf_change_D(int n, double* D, int order, double factor) {
  double R[BDF_MAX_ORDER + 1][BDF_MAX_ORDER + 1], U[BDF_MAX_ORDER + 1][BDF_MAX_ORDER + 1];
  double RU[BDF_MAX_ORDER + 1][BDF_MAX_ORDER + 1];
  double* out = D + (BDF_MAX_ORDER + 3) * n;
  bdf_compute_R(order, factor, R);
  bdf_compute_R(order, 1.0, U);
  for (int i = 0; i <= order; ++i)
    for (int j = 0; j <= order; ++j) {
      double s = 0;
      for (int k = 0; k <= order; ++k) s += R[i][k] * U[k][j];
      RU[i][j] = s;
    }
  for (int j = 0; j <= order; ++j) {      /* (row by row: the inner loops run over n) */
    double* o = out + j * n;
    for (int c = 0; c < n; ++c) o[c] = 0;
    for (int i = 0; i <= order; ++i)
      for (int c = 0; c < n; ++c) o[c] += RU[i][j] * D[i * n + c];
  }
  memcpy(D, out, (order + 1) * n * sizeof(double));
}

/* Newton iterations on the BDF system (SciPy's solve_bdf_system); 1 when converged.
 * y, d (n) are outputs. *rate: in, a rate of convergence to judge the first iteration by
 * (< 0: none, SciPy's; then at least two iterations); out, the last one measured. */
static int bdf_newton(const bdf_problem* P, double t_new, const double* y_predict, double c,
                      const double* psi, const double* LU, const int* piv, const double* scale,
                      double tol, double* y, double* d, double* f, double* dy, int* n_iter,
                      double* rate_io) {
  int n = BDF_DIM(P->n), k, converged = 0;
  double dy_norm_old = -1, rate_first = *rate_io;
  memcpy(y, y_predict, n * sizeof(double));
  memset(d, 0, n * sizeof(double));
  for (k = 0; k < BDF_NEWTON_MAXITER; ++k) {
    if (!bdf_eval_f(P, t_new, y, f)) break;
    for (int i = 0; i < n; ++i) dy[i] = c * f[i] - psi[i] - d[i];
    bdf_lu_solve(n, LU, piv, dy);
    double dy_norm = bdf_rms(n, dy, scale);
    double rate = dy_norm_old < 0 ? -1 : dy_norm / dy_norm_old;
    if (rate >= 0 && (rate >= 1 ||
                      pow(rate, BDF_NEWTON_MAXITER - k) / (1 - rate) * dy_norm > tol))
      break;
    if (rate >= 0) *rate_io = rate;
    else if (rate_first > 0 && rate_first < 1) rate = rate_first;
    for (int i = 0; i < n; ++i) y[i] += dy[i], d[i] += dy[i];
    if (dy_norm == 0 || (rate >= 0 && rate / (1 - rate) * dy_norm < tol)) {
      converged = 1;
      break;
    }
    dy_norm_old = dy_norm;
  }
  *n_iter = k + 1 > BDF_NEWTON_MAXITER ? BDF_NEWTON_MAXITER : k + 1;
  return converged;
}

/* Hairer, Norsett, Wanner, Solving ODEs I, sec. II.4 (SciPy's select_initial_step). */
static double bdf_initial_step(const bdf_problem* P, double t0, const double* y0,
                               double t_bound, double max_step, const double* f0, double rtol,
                               const double* atol, double* scale, double* y1, double* f1,
                               int* ok) {
  int n = BDF_DIM(P->n);
  double interval = fabs(t_bound - t0);
  if (interval == 0) return 0;
  for (int i = 0; i < n; ++i) scale[i] = atol[i] + fabs(y0[i]) * rtol;
  double d0 = bdf_rms(n, y0, scale), d1 = bdf_rms(n, f0, scale);
  double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
  if (h0 > interval) h0 = interval;
  for (int i = 0; i < n; ++i) y1[i] = y0[i] + h0 * f0[i];
  *ok = bdf_eval_f(P, t0 + h0, y1, f1);
  if (!*ok) return 0;
  for (int i = 0; i < n; ++i) f1[i] -= f0[i];
  double d2 = bdf_rms(n, f1, scale) / h0;
  double h1 = (d1 <= 1e-15 && d2 <= 1e-15) ? fmax(1e-6, h0 * 1e-3)
                                            : pow(0.01 / fmax(d1, d2), 1.0 / 2);
  double h = fmin(fmin(100 * h0, h1), interval);
  return max_step > 0 ? fmin(h, max_step) : h;
}

/* y(t) of the step's interpolating polynomial (SciPy's BdfDenseOutput). */
static void bdf_dense_output(int n, const double* D, int order, double t_step, double h,
                             double t, double* y) {
  double p = 1;
  memcpy(y, D, n * sizeof(double));
  for (int j = 0; j < order; ++j) {
    p *= (t - (t_step - h * j)) / (h * (1 + j));
    for (int i = 0; i < n; ++i) y[i] += D[(j + 1) * n + i] * p;
  }
}

/* The integrator between calls: its options, its history (the backward differences D of
 * the last step, the order and step size, the Jacobian and the LU of I - c J) and the work
 * arrays. bdf_solve keeps one on its stack; a caller that integrates on (a sampled-data
 * loop, one call per control period) keeps one of its own and calls bdf_advance again. */
typedef struct {
  bdf_problem P;
  double rtol, max_step, newton_tol;
  const double* atol;
  long max_steps;
  int carry;            /* 1: history kept across output times (see bdf_advance) */
  double t, h_abs;      /* where the last step ended, and the next step size */
  double rate;          /* carry: the Newton iteration's last rate of convergence */
  int order, n_equal_steps, lu_valid;
  double *D, *J, *LU, *y_predict, *psi, *y_new, *d, *fv, *dy, *scale, *tmp;
  int* piv;
  double gamma[BDF_MAX_ORDER + 1], alpha[BDF_MAX_ORDER + 1], error_const[BDF_MAX_ORDER + 2];
} bdf_memory;

/* A step ending within this fraction of its size before the last output time ends on it,
 * and one changed by less than it counts as of equal size (carry mode only: rounding of
 * the sample times must neither leave a sliver of a step nor restart the order control). */
#define BDF_CARRY_SNAP 1e-6
/* A step size off the remaining time by less than this fraction (the rounding of sample
 * times k T, 4e-12 at t = 12 s for T = 1 ms) is taken without rescaling the history. */
#define BDF_CARRY_ROUNDING 1e-10
/* A new step size chosen in carry mode is made span / k, k whole: the first such size
 * below it, or above it by less than this fraction of a tile (then within the step-size
 * control's safety factor of 0.9). */
#define BDF_CARRY_TILE 0.1
/* carry: Newton iterations on an old Jacobian from which it is re-evaluated (see bdf_advance) */
#define BDF_CARRY_REFRESH_ITER 4

/* span / k for the whole k = ceil(span / h - slack), at least 1 (so at most span); h
 * itself where span / h is not a usable number. */
static double bdf_tile(double h, double span, double slack) {
  double k = ceil(span / h - slack);
  if (!(k < 1e15)) return h;
  return span / (k < 1 ? 1 : k);
}

/* Options and work arrays into M; BDF_OK or BDF_BAD_INPUT. carry: see bdf_advance. */
static int bdf_setup(bdf_memory* M, int n, bdf_function f, bdf_function jac, void* data,
                     const bdf_options* opt, int carry, double* stats, double* work,
                     int* piv) {
  double kappa[BDF_MAX_ORDER + 1] = {0, -0.1850, -1.0 / 9, -0.0823, -0.0415, 0};
  M->P.n = n, M->P.f = f, M->P.jac = jac, M->P.data = data, M->P.stats = stats;
  M->rtol = fmax(opt->rtol, 100 * DBL_EPSILON);   /* as SciPy */
  M->atol = opt->atol;
  M->max_step = opt->max_step > 0 ? opt->max_step : INFINITY;
  M->max_steps = opt->max_steps;
  M->carry = carry;
  M->D = work;                 /* (MAX_ORDER + 3) x n, then MAX_ORDER + 1 scratch rows */
  M->J = M->D + (2 * BDF_MAX_ORDER + 4) * n;   /* (D's scratch rows, then) n x n */
  M->LU = M->J + n * n;                        /* n x n */
  M->y_predict = M->LU + n * n, M->psi = M->y_predict + n, M->y_new = M->psi + n;
  M->d = M->y_new + n, M->fv = M->d + n, M->dy = M->fv + n, M->scale = M->dy + n;
  M->tmp = M->scale + n;
  M->piv = piv;
  M->gamma[0] = 0;
  for (int k = 1; k <= BDF_MAX_ORDER; ++k) M->gamma[k] = M->gamma[k - 1] + 1.0 / k;
  for (int k = 0; k <= BDF_MAX_ORDER; ++k) {
    M->alpha[k] = (1 - kappa[k]) * M->gamma[k];
    M->error_const[k] = kappa[k] * M->gamma[k] + 1.0 / (k + 1);
  }
  M->newton_tol = opt->newton_tol > 0 ? opt->newton_tol
                  : fmax(10 * DBL_EPSILON / M->rtol, fmin(0.03, sqrt(M->rtol)));
  M->t = 0, M->h_abs = 0, M->order = 1, M->n_equal_steps = 0, M->lu_valid = 0, M->rate = -1;
  if (n <= 0 || !(opt->rtol > 0)) return BDF_BAD_INPUT;
#ifdef BDF_N
  if (n != BDF_N) return BDF_BAD_INPUT;     /* (the loops run over BDF_N states) */
#endif
  for (int i = 0; i < n; ++i)
    if (!(M->atol[i] >= 0)) return BDF_BAD_INPUT;
  return BDF_OK;
}

/* The first step from (t0, y0) towards t_bound: f, the initial step size (first_step if
 * > 0), the Jacobian, the history of order 1. */
static int bdf_start(bdf_memory* M, double t0, const double* y0, double t_bound,
                     double first_step) {
  const bdf_problem* P = &M->P;
  int n = BDF_DIM(P->n), ok = 1;
  if (!bdf_finite(n, y0) || !(t0 - t0 == 0) || !(t_bound - t0 >= 0)) return BDF_BAD_INPUT;
  M->t = t0;
  P->stats[BDF_STAT_T] = t0;
  if (!bdf_eval_f(P, t0, y0, M->fv)) return BDF_NOT_FINITE;
  double max_step = M->max_step < INFINITY ? M->max_step : 0;
  M->h_abs = first_step > 0 ? fmin(first_step, t_bound - t0)
             : bdf_initial_step(P, t0, y0, t_bound, max_step, M->fv, M->rtol, M->atol,
                                M->scale, M->tmp, M->dy, &ok);
  if (!ok) return BDF_NOT_FINITE;
  if (!bdf_eval_jac(P, t0, y0, M->J)) return BDF_NOT_FINITE;
  memcpy(M->D, y0, n * sizeof(double));
  for (int i = 0; i < n; ++i) M->D[n + i] = M->fv[i] * M->h_abs;
  M->order = 1, M->n_equal_steps = 0, M->lu_valid = 0;
  return BDF_OK;
}

/* After the right-hand side has changed at the current time t_n (a new zero-order-held
 * input among its parameters): the history's polynomial P(t) gets the terms
 * (t - t_n) c + (t - t_n)^2 J c / 2 that give it the new solution's slope f(t_n, y_n) and,
 * with the Jacobian J kept (exactly where J does not depend on the input), the jump of
 * its curvature J c; its value at t_n and its higher differences (the error estimates)
 * stay. In backward differences on steps of h, h P'(t_n) = sum_j D[j] / j, a linear term
 * adds h c to D[1], a quadratic one q t^2 / 2 adds -h^2 q / 2 to D[1] and h^2 q to D[2].
 * jump (n) NULL: c is the new f(t_n, y_n) less the history's slope (one evaluation of f);
 * else c = jump, the change of f at (t_n, y_n) the caller computed (f_new - f_old, from
 * the rows of f that depend on the input alone): the history's slope, which satisfied the
 * BDF formula of the last step, keeps its part from the old f. The Newton iteration
 * refreshes a Jacobian gone stale. */
static inline int bdf_rebase(bdf_memory* M, const double* jump) {
  const bdf_problem* P = &M->P;
  int n = BDF_DIM(P->n);
  double *D = M->D, *hc = M->tmp;
  if (jump) {
    if (!bdf_finite(n, jump)) return BDF_NOT_FINITE;
    for (int i = 0; i < n; ++i) hc[i] = M->h_abs * jump[i], D[n + i] += hc[i];
  } else {
    if (!bdf_eval_f(P, M->t, D, M->fv)) return BDF_NOT_FINITE;
    for (int i = 0; i < n; ++i) {
      double slope = 0;
      for (int j = 1; j <= M->order; ++j) slope += D[j * n + i] / j;
      hc[i] = M->h_abs * M->fv[i] - slope;
      D[n + i] += hc[i];
    }
  }
  if (M->order >= 2) {     /* (at order 1 the polynomial has no curvature) */
    double* hhq = M->dy;
    for (int i = 0; i < n; ++i) hhq[i] = 0;
    for (int k = 0; k < n; ++k)
      for (int i = 0; i < n; ++i) hhq[i] += M->J[i + k * n] * hc[k];
    for (int i = 0; i < n; ++i) {
      hhq[i] *= M->h_abs;
      D[n + i] -= 0.5 * hhq[i];
      D[2 * n + i] += hhq[i];
    }
  }
  return BDF_OK;
}

/* Steps on from M->t and writes y at the increasing times t_out (n_out, all > M->t) into
 * y_out (n_out x n, row-major); *n_done rows were written. Without carry the last step is
 * cut to end on t_out[n_out - 1] as SciPy's (the history then serves no further call).
 * With carry the steps up to it are made equal, a step landing within BDF_CARRY_SNAP of it
 * ends on it, and a step resized by less than BDF_CARRY_SNAP keeps the order control's
 * count of equal steps and the LU: calls one control period long each go on with the
 * order and step size reached (for a new held input call bdf_rebase before). */
static int bdf_advance(bdf_memory* M, long n_out, const double* t_out, double* y_out,
                       long* n_done) {
  const bdf_problem* P = &M->P;
  double* stats = P->stats;
  const int n = BDF_DIM(P->n);
  const double rtol = M->rtol, *atol = M->atol, max_step = M->max_step;
  const double *gamma = M->gamma, *alpha = M->alpha, *error_const = M->error_const;
  double *D = M->D, *J = M->J, *LU = M->LU, *y_predict = M->y_predict, *psi = M->psi;
  double *y_new = M->y_new, *d = M->d, *fv = M->fv, *dy = M->dy, *scale = M->scale;
  double* tmp = M->tmp;
  int* piv = M->piv;
  long out = 0, steps_since_output = 0;
  double t = M->t, h_abs = M->h_abs;
  int order = M->order, n_equal_steps = M->n_equal_steps, lu_valid = M->lu_valid;
  double rate = M->carry ? M->rate : -1;
  int code = BDF_OK;

  *n_done = 0;
  if (n_out <= 0) return BDF_OK;
  if (!bdf_finite(n_out, t_out)) return BDF_BAD_INPUT;
  for (long k = 0; k < n_out; ++k)
    if (!(k ? t_out[k] >= t_out[k - 1] : t_out[0] > t)) return BDF_BAD_INPUT;
  const double t_bound = t_out[n_out - 1], span = t_bound - t;
  /* carry: a step off span by the rounding of the sample times alone (BDF_CARRY_ROUNDING,
   * or a few ulps of t_bound late in a long run) is taken without rescaling D */
  const double rounding = fmax(BDF_CARRY_ROUNDING, 16 * DBL_EPSILON * fabs(t_bound) / span);

  while (t < t_bound) {
    if (M->max_steps > 0 && steps_since_output >= M->max_steps) {
      code = BDF_TOO_MANY_STEPS;
      break;
    }
    /* ---- one step (SciPy's BDF._step_impl) ---- */
    double min_step = 10 * fabs(nextafter(t, INFINITY) - t);
    if (h_abs > max_step) {
      bdf_change_D(n, D, order, max_step / h_abs);
      h_abs = max_step, n_equal_steps = 0;
    } else if (h_abs < min_step) {
      bdf_change_D(n, D, order, min_step / h_abs);
      h_abs = min_step, n_equal_steps = 0;
    }
    if (M->carry && t_bound - t > (1 + BDF_CARRY_SNAP) * h_abs) {
      /* equal steps to the output time, so that the order control's count goes on */
      double h_even = (t_bound - t) / ceil((t_bound - t) / h_abs - BDF_CARRY_SNAP);
      if (h_even < (1 - BDF_CARRY_SNAP) * h_abs) {
        bdf_change_D(n, D, order, h_even / h_abs);
        h_abs = h_even, n_equal_steps = 0, lu_valid = 0;
      }
    }
    int current_jac = 0, accepted = 0, n_iter = 0;
    double t_new = t, error_norm = 0, safety = 0;
    while (!accepted) {
      if (h_abs < min_step) {
        code = BDF_STEP_TOO_SMALL;
        break;
      }
      t_new = t + h_abs;
      if (t_new - t_bound > 0 || (M->carry && t_bound - t_new <= BDF_CARRY_SNAP * h_abs)) {
        double factor = fabs(t_bound - t) / h_abs;
        t_new = t_bound;
        /* (carry: a factor off 1 by the rounding of the sample times alone leaves D as is) */
        if (!M->carry || fabs(factor - 1) > rounding) bdf_change_D(n, D, order, factor);
        if (!M->carry || fabs(factor - 1) > BDF_CARRY_SNAP) n_equal_steps = 0, lu_valid = 0;
      }
      double h = t_new - t;
      h_abs = fabs(h);
      for (int i = 0; i < n; ++i) y_predict[i] = D[i], psi[i] = 0;
      for (int j = 1; j <= order; ++j)    /* (row by row: the inner loops run over n) */
        for (int i = 0; i < n; ++i)
          y_predict[i] += D[j * n + i], psi[i] += D[j * n + i] * gamma[j];
      for (int i = 0; i < n; ++i) {
        psi[i] /= alpha[order];
        scale[i] = atol[i] + rtol * fabs(y_predict[i]);
      }
      double c = h / alpha[order];
      int converged = 0;
      while (!converged) {
        if (!lu_valid) {
          for (int k = 0; k < n * n; ++k) LU[k] = -c * J[k];
          for (int i = 0; i < n; ++i) LU[i + i * n] += 1;
          stats[BDF_STAT_NLU] += 1;
          lu_valid = bdf_lu_factor(n, LU, piv);
          /* carry: a rate measured on the old LU does not judge this one (a rate kept across
           * new LUs went stale: on tests/data/slewing_rack.toml's cycle at rtol 1e-8, with a
           * port relief open, the first iterates it accepted left 1.8e-5 rad in the slew
           * angle; tests/test_fmu_rack.py). Re-measuring on the same LU as well (every few
           * steps) fails at rest: the predictor exact to round-off, the second iterate's
           * rate is noise >= 1 and the step collapses (excavator_arm's PI at t = 0.039 s). */
          rate = -1;
        }
        if (lu_valid)
          converged = bdf_newton(P, t_new, y_predict, c, psi, LU, piv, scale, M->newton_tol,
                                 y_new, d, fv, dy, &n_iter, &rate);
        if (!M->carry) rate = -1;
        if (!converged) {
          if (current_jac) break;
          if (!bdf_eval_jac(P, t_new, y_predict, J)) break;
          lu_valid = 0, current_jac = 1;
        }
      }
      if (!converged) {
        stats[BDF_STAT_NEWTON_FAILS] += 1;
        h_abs *= 0.5;
        bdf_change_D(n, D, order, 0.5);
        n_equal_steps = 0, lu_valid = 0;
        continue;
      }
      safety = 0.9 * (2 * BDF_NEWTON_MAXITER + 1) / (2 * BDF_NEWTON_MAXITER + n_iter);
      for (int i = 0; i < n; ++i) {
        scale[i] = atol[i] + rtol * fabs(y_new[i]);
        tmp[i] = error_const[order] * d[i];
      }
      error_norm = bdf_rms(n, tmp, scale);
      if (error_norm > 1) {
        stats[BDF_STAT_ERROR_FAILS] += 1;
        double factor = fmax(BDF_MIN_FACTOR, safety * pow(error_norm, -1.0 / (order + 1)));
        if (M->carry) factor = bdf_tile(h_abs * factor, span, BDF_CARRY_SNAP) / h_abs;
        h_abs *= factor;
        bdf_change_D(n, D, order, factor);
        n_equal_steps = 0;
      } else {
        accepted = 1;
      }
    }
    if (!accepted) break;
    n_equal_steps += 1;
    stats[BDF_STAT_STEPS] += 1, steps_since_output += 1;
    t = t_new;
    /* carry: a Jacobian kept for a whole run goes stale (e.g. taken where a valve was
     * saturated): Newton still converges, but slowly, and the step-size control's safety
     * factor shrinks with its iterations. A step that needed BDF_CARRY_REFRESH_ITER or more
     * iterations on an old Jacobian gets a new one at its end, as CVODE refreshes its own. */
    if (M->carry && !current_jac && n_iter >= BDF_CARRY_REFRESH_ITER) {
      if (bdf_eval_jac(P, t_new, y_new, J)) lu_valid = 0, rate = -1;
    }
    for (int i = 0; i < n; ++i) {
      D[(order + 2) * n + i] = d[i] - D[(order + 1) * n + i];
      D[(order + 1) * n + i] = d[i];
    }
    for (int j = order; j >= 0; --j)
      for (int i = 0; i < n; ++i) D[j * n + i] += D[(j + 1) * n + i];

    if (n_equal_steps >= order + 1) {   /* choose the order and step size */
      double norms[3], factors[3];
      if (order > 1) {
        for (int i = 0; i < n; ++i) tmp[i] = error_const[order - 1] * D[order * n + i];
        norms[0] = bdf_rms(n, tmp, scale);
      } else {
        norms[0] = INFINITY;
      }
      norms[1] = error_norm;
      if (order < BDF_MAX_ORDER) {
        for (int i = 0; i < n; ++i) tmp[i] = error_const[order + 1] * D[(order + 2) * n + i];
        norms[2] = bdf_rms(n, tmp, scale);
      } else {
        norms[2] = INFINITY;
      }
      int best = 0;
      for (int k = 0; k < 3; ++k) {
        factors[k] = pow(norms[k], -1.0 / (order + k));   /* inf for a zero norm */
        if (factors[k] > factors[best]) best = k;
      }
      order += best - 1;
      double factor = fmin(BDF_MAX_FACTOR, safety * factors[best]);
      /* carry: a step that tiles this call's span (the next call's steps end on its output
       * time too, so no longer than it); at that size already, D and the LU stay */
      if (M->carry)
        factor = bdf_tile(fmin(h_abs * factor, max_step), span, BDF_CARRY_TILE) / h_abs;
      if (!M->carry || fabs(factor - 1) > rounding) {
        h_abs *= factor;
        bdf_change_D(n, D, order, factor);
        lu_valid = 0;
      }
      if (best != 1) lu_valid = 0;
      n_equal_steps = 0;
    }
    /* ---- outputs in (previous t, t] from this step's polynomial ---- */
    while (out < n_out && t_out[out] <= t) {
      if (t_out[out] == t)
        memcpy(y_out + n * out, D, n * sizeof(double));
      else
        bdf_dense_output(n, D, order, t, h_abs, t_out[out], y_out + n * out);
      ++out, steps_since_output = 0;
    }
    *n_done = out;
    stats[BDF_STAT_T] = t, stats[BDF_STAT_H] = h_abs, stats[BDF_STAT_ORDER] = order;
  }
  M->t = t, M->h_abs = h_abs;
  M->order = order, M->n_equal_steps = n_equal_steps, M->lu_valid = lu_valid, M->rate = rate;
  return code;
}

/* Integrates y' = f(t, y) from (t0, y0) and writes y at the increasing times t_out (n_out)
 * into y_out (n_out x n, row-major). Returns BDF_OK or a failure code; *n_done is the
 * number of rows written (all of them on success); stats (BDF_N_STATS) gets counters. */
static int bdf_solve(int n, bdf_function f, bdf_function jac, void* data, double t0,
                     const double* y0, long n_out, const double* t_out, double* y_out,
                     const bdf_options* opt, double* stats, double* work, int* piv,
                     long* n_done) {
  bdf_memory M;
  long out = 0, done = 0;
  memset(stats, 0, BDF_N_STATS * sizeof(double));
  *n_done = 0;
  int code = bdf_setup(&M, n, f, jac, data, opt, 0, stats, work, piv);
  if (code) return code;
  if (n_out <= 0 || !bdf_finite(n, y0) || !bdf_finite(n_out, t_out) || !(t0 - t0 == 0))
    return BDF_BAD_INPUT;
  for (long k = 0; k < n_out; ++k)
    if (!(t_out[k] >= (k ? t_out[k - 1] : t0))) return BDF_BAD_INPUT;
  stats[BDF_STAT_T] = t0;
  while (out < n_out && t_out[out] == t0) memcpy(y_out + n * out++, y0, n * sizeof(double));
  *n_done = out;
  if (out == n_out) return BDF_OK;
  code = bdf_start(&M, t0, y0, t_out[n_out - 1], opt->first_step);
  if (code) return code;
  code = bdf_advance(&M, n_out - out, t_out + out, y_out + n * out, &done);
  *n_done = out + done;
  return code;
}
