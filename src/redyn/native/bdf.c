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
 * stale Jacobian is always found out). With newton_tol <= 0 the integrator takes the same
 * steps as SciPy's.
 *
 * No allocation: the caller passes a workspace of BDF_WORK_SIZE(n) doubles and n ints.
 * Matrices are dense, column-major (as CasADi writes them). Everything is static: the file
 * is included in the C that uses it (redyn's compiled simulator, the exported model).
 */
#include <float.h>
#include <math.h>
#include <string.h>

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
 * t, h, order. */
enum { BDF_STAT_STEPS, BDF_STAT_NFEV, BDF_STAT_NJEV, BDF_STAT_NLU, BDF_STAT_ERROR_FAILS,
       BDF_STAT_NEWTON_FAILS, BDF_STAT_T, BDF_STAT_H, BDF_STAT_ORDER, BDF_N_STATS };

/* Doubles of workspace for n states. */
#define BDF_WORK_SIZE(n) ((BDF_MAX_ORDER + 3) * (n) + 2 * (n) * (n) + 8 * (n))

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
  return P->f(P->data, t, y, out) == 0 && bdf_finite(P->n, out);
}

static int bdf_eval_jac(const bdf_problem* P, double t, const double* y, double* J) {
  P->stats[BDF_STAT_NJEV] += 1;
  return P->jac(P->data, t, y, J) == 0 && bdf_finite(P->n * P->n, J);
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

/* LU with partial pivoting of the column-major n x n matrix A, in place; 0 if singular. */
static int bdf_lu_factor(int n, double* A, int* piv) {
  for (int k = 0; k < n; ++k) {
    int p = k;
    double best = fabs(A[k + k * n]);
    for (int i = k + 1; i < n; ++i)
      if (fabs(A[i + k * n]) > best) best = fabs(A[i + k * n]), p = i;
    piv[k] = p;
    if (best == 0 || !(best - best == 0)) return 0;
    if (p != k)
      for (int j = 0; j < n; ++j) {
        double tmp = A[k + j * n];
        A[k + j * n] = A[p + j * n];
        A[p + j * n] = tmp;
      }
    double inv = 1.0 / A[k + k * n];
    for (int i = k + 1; i < n; ++i) A[i + k * n] *= inv;
    for (int j = k + 1; j < n; ++j) {
      double a = A[k + j * n];
      if (a != 0)
        for (int i = k + 1; i < n; ++i) A[i + j * n] -= A[i + k * n] * a;
    }
  }
  return 1;
}

/* Solves (LU) x = b in place: the row interchanges first (as LAPACK's getrs), then the
 * unit lower and the upper triangle. */
static void bdf_lu_solve(int n, const double* LU, const int* piv, double* b) {
  for (int k = 0; k < n; ++k)
    if (piv[k] != k) {
      double tmp = b[k];
      b[k] = b[piv[k]];
      b[piv[k]] = tmp;
    }
  for (int k = 0; k < n; ++k)
    for (int i = k + 1; i < n; ++i) b[i] -= LU[i + k * n] * b[k];
  for (int k = n - 1; k >= 0; --k) {
    b[k] /= LU[k + k * n];
    for (int i = 0; i < k; ++i) b[i] -= LU[i + k * n] * b[k];
  }
}

/* R(order, factor): (order+1)^2, row-major; cumulative products of the rows of M. */
static void bdf_compute_R(int order, double factor, double R[][BDF_MAX_ORDER + 1]) {
  for (int j = 0; j <= order; ++j) R[0][j] = 1;
  for (int i = 1; i <= order; ++i)
    for (int j = 0; j <= order; ++j)
      R[i][j] = R[i - 1][j] * (j == 0 ? 0.0 : (i - 1 - factor * j) / i);
}

/* D[:order+1] <- (R U)^T D[:order+1] for a step size changed by factor. */
static void bdf_change_D(int n, double* D, int order, double factor) {
  double R[BDF_MAX_ORDER + 1][BDF_MAX_ORDER + 1], U[BDF_MAX_ORDER + 1][BDF_MAX_ORDER + 1];
  double RU[BDF_MAX_ORDER + 1][BDF_MAX_ORDER + 1], tmp[BDF_MAX_ORDER + 1];
  bdf_compute_R(order, factor, R);
  bdf_compute_R(order, 1.0, U);
  for (int i = 0; i <= order; ++i)
    for (int j = 0; j <= order; ++j) {
      double s = 0;
      for (int k = 0; k <= order; ++k) s += R[i][k] * U[k][j];
      RU[i][j] = s;
    }
  for (int c = 0; c < n; ++c) {
    for (int j = 0; j <= order; ++j) {
      double s = 0;
      for (int i = 0; i <= order; ++i) s += RU[i][j] * D[i * n + c];
      tmp[j] = s;
    }
    for (int j = 0; j <= order; ++j) D[j * n + c] = tmp[j];
  }
}

/* Newton iterations on the BDF system (SciPy's solve_bdf_system); 1 when converged.
 * y, d (n) are outputs. */
static int bdf_newton(const bdf_problem* P, double t_new, const double* y_predict, double c,
                      const double* psi, const double* LU, const int* piv, const double* scale,
                      double tol, double* y, double* d, double* f, double* dy, int* n_iter) {
  int n = P->n, k, converged = 0;
  double dy_norm_old = -1;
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
  int n = P->n;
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

/* Integrates y' = f(t, y) from (t0, y0) and writes y at the increasing times t_out (n_out)
 * into y_out (n_out x n, row-major). Returns BDF_OK or a failure code; *n_done is the
 * number of rows written (all of them on success); stats (BDF_N_STATS) gets counters. */
static int bdf_solve(int n, bdf_function f, bdf_function jac, void* data, double t0,
                     const double* y0, long n_out, const double* t_out, double* y_out,
                     const bdf_options* opt, double* stats, double* work, int* piv,
                     long* n_done) {
  bdf_problem P = {n, f, jac, data, stats};
  const double rtol = fmax(opt->rtol, 100 * DBL_EPSILON), *atol = opt->atol;   /* as SciPy */
  const double max_step = opt->max_step > 0 ? opt->max_step : INFINITY;
  double* D = work;                              /* (MAX_ORDER + 3) x n */
  double* J = D + (BDF_MAX_ORDER + 3) * n;       /* n x n */
  double* LU = J + n * n;                        /* n x n */
  double *y_predict = LU + n * n, *psi = y_predict + n, *y_new = psi + n, *d = y_new + n,
         *fv = d + n, *dy = fv + n, *scale = dy + n, *tmp = scale + n;
  double kappa[BDF_MAX_ORDER + 1] = {0, -0.1850, -1.0 / 9, -0.0823, -0.0415, 0};
  double gamma[BDF_MAX_ORDER + 1], alpha[BDF_MAX_ORDER + 1], error_const[BDF_MAX_ORDER + 2];
  long out = 0, steps_since_output = 0;

  memset(stats, 0, BDF_N_STATS * sizeof(double));
  *n_done = 0;
  if (n <= 0 || n_out <= 0 || !(opt->rtol > 0) || !bdf_finite(n, y0) ||
      !bdf_finite(n_out, t_out) || !(t0 - t0 == 0))
    return BDF_BAD_INPUT;
  for (int i = 0; i < n; ++i)
    if (!(atol[i] >= 0)) return BDF_BAD_INPUT;
  for (long k = 0; k < n_out; ++k)
    if (!(t_out[k] >= (k ? t_out[k - 1] : t0))) return BDF_BAD_INPUT;
  const double t_bound = t_out[n_out - 1];
  double t = t0;
  stats[BDF_STAT_T] = t0;
  while (out < n_out && t_out[out] == t0) memcpy(y_out + n * out++, y0, n * sizeof(double));
  *n_done = out;
  if (out == n_out) return BDF_OK;

  gamma[0] = 0;
  for (int k = 1; k <= BDF_MAX_ORDER; ++k) gamma[k] = gamma[k - 1] + 1.0 / k;
  for (int k = 0; k <= BDF_MAX_ORDER; ++k) {
    alpha[k] = (1 - kappa[k]) * gamma[k];
    error_const[k] = kappa[k] * gamma[k] + 1.0 / (k + 1);
  }
  const double newton_tol = opt->newton_tol > 0 ? opt->newton_tol
                            : fmax(10 * DBL_EPSILON / rtol, fmin(0.03, sqrt(rtol)));

  if (!bdf_eval_f(&P, t0, y0, fv)) return BDF_NOT_FINITE;
  int ok = 1;
  double h_abs = opt->first_step > 0 ? fmin(opt->first_step, t_bound - t0)
                                     : bdf_initial_step(&P, t0, y0, t_bound, opt->max_step, fv,
                                                        rtol, atol, scale, tmp, dy, &ok);
  if (!ok) return BDF_NOT_FINITE;
  if (!bdf_eval_jac(&P, t0, y0, J)) return BDF_NOT_FINITE;
  memcpy(D, y0, n * sizeof(double));
  for (int i = 0; i < n; ++i) D[n + i] = fv[i] * h_abs;
  int order = 1, n_equal_steps = 0, lu_valid = 0;

  while (t < t_bound) {
    if (opt->max_steps > 0 && steps_since_output >= opt->max_steps) return BDF_TOO_MANY_STEPS;
    /* ---- one step (SciPy's BDF._step_impl) ---- */
    double min_step = 10 * fabs(nextafter(t, INFINITY) - t);
    if (h_abs > max_step) {
      bdf_change_D(n, D, order, max_step / h_abs);
      h_abs = max_step, n_equal_steps = 0;
    } else if (h_abs < min_step) {
      bdf_change_D(n, D, order, min_step / h_abs);
      h_abs = min_step, n_equal_steps = 0;
    }
    int current_jac = 0, accepted = 0, n_iter = 0;
    double t_new = t, error_norm = 0, safety = 0;
    while (!accepted) {
      if (h_abs < min_step) return BDF_STEP_TOO_SMALL;
      t_new = t + h_abs;
      if (t_new - t_bound > 0) {
        t_new = t_bound;
        bdf_change_D(n, D, order, fabs(t_new - t) / h_abs);
        n_equal_steps = 0, lu_valid = 0;
      }
      double h = t_new - t;
      h_abs = fabs(h);
      for (int i = 0; i < n; ++i) {
        double s = 0, ps = 0;
        for (int j = 0; j <= order; ++j) s += D[j * n + i];
        for (int j = 1; j <= order; ++j) ps += D[j * n + i] * gamma[j];
        y_predict[i] = s, psi[i] = ps / alpha[order];
        scale[i] = atol[i] + rtol * fabs(s);
      }
      double c = h / alpha[order];
      int converged = 0;
      while (!converged) {
        if (!lu_valid) {
          for (int k = 0; k < n * n; ++k) LU[k] = -c * J[k];
          for (int i = 0; i < n; ++i) LU[i + i * n] += 1;
          stats[BDF_STAT_NLU] += 1;
          lu_valid = bdf_lu_factor(n, LU, piv);
        }
        if (lu_valid)
          converged = bdf_newton(&P, t_new, y_predict, c, psi, LU, piv, scale, newton_tol,
                                 y_new, d, fv, dy, &n_iter);
        if (!converged) {
          if (current_jac) break;
          if (!bdf_eval_jac(&P, t_new, y_predict, J)) break;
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
        h_abs *= factor;
        bdf_change_D(n, D, order, factor);
        n_equal_steps = 0;
      } else {
        accepted = 1;
      }
    }
    n_equal_steps += 1;
    stats[BDF_STAT_STEPS] += 1, steps_since_output += 1;
    t = t_new;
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
      h_abs *= factor;
      bdf_change_D(n, D, order, factor);
      n_equal_steps = 0, lu_valid = 0;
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
  return BDF_OK;
}
