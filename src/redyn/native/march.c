/* redyn: the pressure-compensated valve's feedforward march (control/valve_inverse.py,
 * march_compensated) in C, step for step the same arithmetic as the Python it replaces:
 * backward Euler in the chamber pressures, per sample one root in the rod pressure P2
 * per branch by Brent's method (SciPy's brentq.c, the same iterations), the branch with
 * an opening s >= 0 taken (the previous one when both are). */
#include <math.h>

typedef struct {
  double A1, A2, ct, ps, pt, G1, G2, dl, band, dP;      /* the cylinder and valve */
  double Fj, vj, c1, c2, p1k, p2k;                       /* this sample */
} march_sample;

static double march_ss(double dp, double dl) {           /* signed_sqrt (Pa^0.5) */
  if (fabs(dp) < dl) {
    double r = dp / dl;
    return sqrt(dl) * r * (5 - r * r) / 4;
  }
  return copysign(sqrt(fabs(dp)), dp);
}

static double march_smin(double a, double b, double w) {  /* smooth_min */
  double gap = a - b;
  if (fabs(gap) < w) return (a + b) / 2 - (gap * gap + w * w) / (4 * w);
  return b < a ? b : a;
}

static void march_demands(const march_sample* s, double p2, double* p1, double* D1,
                          double* D2) {
  *p1 = (s->Fj + s->A2 * p2) / s->A1;
  double leak = s->ct * (*p1 - p2);
  *D1 = s->A1 * s->vj + leak + s->c1 * (*p1 - s->p1k);
  *D2 = -s->A2 * s->vj - leak + s->c2 * (p2 - s->p2k);
}

static double march_opening(const march_sample* s, double dir, double p2, double* p1,
                            double* D1, double* D2) {
  march_demands(s, p2, p1, D1, D2);
  if (dir > 0) return *D1 / (s->G1 * march_ss(march_smin(s->dP, s->ps - *p1, s->band), s->dl));
  return *D2 / (s->G2 * march_ss(march_smin(s->dP, s->ps - p2, s->band), s->dl));
}

static double march_residual(const march_sample* s, double dir, double p2) {
  double p1, D1, D2, so = march_opening(s, dir, p2, &p1, &D1, &D2);
  if (dir > 0) return D2 + so * s->G2 * march_ss(p2 - s->pt, s->dl);
  return D1 + so * s->G1 * march_ss(p1 - s->pt, s->dl);
}

/* SciPy's brentq (scipy/optimize/Zeros/brentq.c, C. Harris), 100 iterations at most. */
static double march_brentq(const march_sample* s, double dir, double xa, double xb,
                           double xtol, double rtol) {
  double xpre = xa, xcur = xb, xblk = 0., fblk = 0., spre = 0., scur = 0.;
  double fpre = march_residual(s, dir, xpre), fcur = march_residual(s, dir, xcur);
  if (fpre == 0) return xpre;
  if (fcur == 0) return xcur;
  for (int i = 0; i < 100; ++i) {
    if (fpre != 0 && fcur != 0 && (signbit(fpre) != signbit(fcur))) {
      xblk = xpre; fblk = fpre; spre = scur = xcur - xpre;
    }
    if (fabs(fblk) < fabs(fcur)) {
      xpre = xcur; xcur = xblk; xblk = xpre;
      fpre = fcur; fcur = fblk; fblk = fpre;
    }
    double delta = (xtol + rtol * fabs(xcur)) / 2, sbis = (xblk - xcur) / 2;
    if (fcur == 0 || fabs(sbis) < delta) return xcur;
    if (fabs(spre) > delta && fabs(fcur) < fabs(fpre)) {
      double stry;
      if (xpre == xblk) {
        stry = -fcur * (xcur - xpre) / (fcur - fpre);
      } else {
        double dpre = (fpre - fcur) / (xpre - xcur), dblk = (fblk - fcur) / (xblk - xcur);
        stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre));
      }
      double lim = fabs(spre) < 3 * fabs(sbis) - delta ? fabs(spre) : 3 * fabs(sbis) - delta;
      if (2 * fabs(stry) < lim) { spre = scur; scur = stry; }
      else { spre = sbis; scur = sbis; }
    } else {
      spre = sbis; scur = sbis;
    }
    xpre = xcur; fpre = fcur;
    if (fabs(scur) > delta) xcur += scur;
    else xcur += (sbis > 0 ? delta : -delta);
    fcur = march_residual(s, dir, xcur);
  }
  return xcur;
}

/* The march over the samples t (N): inputs F, dd, V1, V2 (N); c = {A1, A2, ct, beta, ps,
 * pt, G1, G2, dl, band, dP, P1[0], P2[0]}; outputs P1, P2, S (opening), sign (N), the
 * entries [0] of S and sign left to the caller. */
void redyn_march_compensated(long N, const double* t, const double* F, const double* dd,
                             const double* V1, const double* V2, const double* c,
                             double* P1, double* P2, double* S, double* sign) {
  march_sample s = {c[0], c[1], c[2], c[4], c[5], c[6], c[7], c[8], c[9], c[10]};
  double beta = c[3], lo_p = s.pt - 1e6, prev = 0.0;
  P1[0] = c[11]; P2[0] = c[12];
  for (long j = 1; j < N; ++j) {
    s.c1 = V1[j] / (beta * (t[j] - t[j - 1]));
    s.c2 = V2[j] / (beta * (t[j] - t[j - 1]));
    s.p1k = P1[j - 1]; s.p2k = P2[j - 1];
    s.Fj = F[j]; s.vj = dd[j];
    double a = (s.A1 * lo_p - s.Fj) / s.A2, lo = lo_p < a ? a : lo_p;
    double top = s.ps - s.band / 2, b = (s.A1 * top - s.Fj) / s.A2, hi = b < top ? b : top;
    double fd[2], f1[2], f2[2], fs[2];
    int n_found = 0;
    for (int k = 0; k < 2; ++k) {
      double dir = k == 0 ? 1.0 : -1.0, p1, D1, D2, d_lo, d_hi;
      if (!(lo < hi)) continue;
      march_demands(&s, lo, &p1, &D1, &D2);
      d_lo = k == 0 ? D1 : D2;
      march_demands(&s, hi, &p1, &D1, &D2);
      d_hi = k == 0 ? D1 : D2;
      if (d_hi <= 0) continue;
      double start = d_lo >= 0 ? lo : lo + (hi - lo) * (-d_lo) / (d_hi - d_lo);
      if (!(march_residual(&s, dir, start) <= 0 && 0 <= march_residual(&s, dir, hi))) continue;
      double p2 = march_brentq(&s, dir, start, hi, 1e-3, 1e-12);
      double so = march_opening(&s, dir, p2, &p1, &D1, &D2);
      fd[n_found] = dir; f1[n_found] = p1; f2[n_found] = p2;
      fs[n_found] = 0.0 > so ? 0.0 : so;   /* Python's max(s, 0.0) */
      ++n_found;
    }
    if (!n_found) {     /* no opening balances both chambers: hold the rod pressure */
      fd[0] = prev != 0.0 ? prev : 1.0; f1[0] = (s.Fj + s.A2 * s.p2k) / s.A1;
      f2[0] = s.p2k; fs[0] = 0.0; n_found = 1;
    }
    int pick = -1;
    if (n_found > 1)
      for (int k = 0; k < n_found && pick < 0; ++k) if (fd[k] == prev) pick = k;
    if (pick < 0) {     /* the smallest opening, the first of equals */
      pick = 0;
      for (int k = 1; k < n_found; ++k) if (fs[k] < fs[pick]) pick = k;
    }
    sign[j] = fd[pick]; P1[j] = f1[pick]; P2[j] = f2[pick]; S[j] = fs[pick];
    prev = fd[pick];
  }
}
