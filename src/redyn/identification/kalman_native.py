"""The Kalman filter, its log-likelihood and the RTS smoother of ``estimate`` as one C loop.

``estimate`` runs its recursions per sample in Python (the reference path, kept for tests
and for machines without a C compiler): about 30 µs a sample, 6 s a pass over a 200 000-row
record. The same recursions here are one C loop per channel, the same formulas in the same
order (predict, Joseph-form update and symmetrization, the smoother's gain from an LU solve
with partial pivoting), so the two paths agree to rounding: the filter and the likelihood
to 1e-12, the smoother's states to 1e-9 and its standard deviations to 1e-6 at 16.7 kHz,
where the RTS covariance recursion itself loses that many digits (both paths are as far
from an extended-precision run; tests/test_large_record.py). The memory is O(N) per
channel block, reused block after block: no (N, k, 3, 3) history.

The model is ``estimate``'s: per channel the state [position, velocity, acceleration],
white jerk of density q, position measured with variance R. The step constants are
computed by NumPy as ``estimate.discretize_constant_acceleration`` computes them, so both
paths see bitwise the same F and Q.
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np

from redyn.errors import MeasurementError
from redyn.native.cache import shared_library

_SOURCE = r"""
/* redyn: constant-acceleration Kalman filter, likelihood and RTS smoother, per channel.
 * c[i*6 + 0..5] = T, T^2/2, T^3/3, T^3/6, T^4/8, T^5/20 of the step i -> i+1, so that
 * F = [1 T T^2/2; 0 1 T; 0 0 1] and Q/q = [T^5/20 T^4/8 T^3/6; . T^3/3 T^2/2; . . T].
 * The products skip the zeros and ones of F and of I - K H: the same sums as the full
 * 3x3 products (adding 0 and multiplying by 1 are exact). Re-entrant: no static data. */
#include <math.h>
#include <string.h>

/* xp = F x, Pp = F P F^T + q Q (Pp stored in full: it is not exactly symmetric). */
static void predict(const double* c, double q, const double* x, const double* P,
                    double* xp, double* Pp) {
  const double T = c[0], T2 = c[1];
  const double Q[9] = {c[5], c[4], c[3], c[4], c[2], c[1], c[3], c[1], c[0]};
  double FP[9];
  xp[0] = x[0] + x[1] * T + x[2] * T2;
  xp[1] = x[1] + x[2] * T;
  xp[2] = x[2];
  for (int b = 0; b < 3; ++b) {
    FP[b] = P[b] + T * P[3+b] + T2 * P[6+b];
    FP[3+b] = P[3+b] + T * P[6+b];
    FP[6+b] = P[6+b];
  }
  for (int a = 0; a < 3; ++a) {
    const double* f = FP + 3*a;
    Pp[3*a] = (f[0] + f[1] * T + f[2] * T2) + q * Q[3*a];
    Pp[3*a+1] = (f[1] + f[2] * T) + q * Q[3*a+1];
    Pp[3*a+2] = f[2] + q * Q[3*a+2];
  }
}

/* Joseph-form update with the position measured: x, P (symmetrized) from xp, Pp; the
 * innovation e and its variance S. */
static void update(const double* xp, const double* Pp, double y, double R,
                   double* x, double* P, double* e_out, double* S_out) {
  const double S = Pp[0] + R;
  const double K[3] = {Pp[0] / S, Pp[3] / S, Pp[6] / S};
  const double e = y - xp[0], k0 = 1.0 - K[0];
  double T[9], Q[9];
  for (int b = 0; b < 3; ++b) {          /* T = (I - K H) Pp */
    T[b] = k0 * Pp[b];
    T[3+b] = -K[1] * Pp[b] + Pp[3+b];
    T[6+b] = -K[2] * Pp[b] + Pp[6+b];
  }
  for (int a = 0; a < 3; ++a) {          /* Q = T (I - K H)^T + R K K^T */
    const double* t = T + 3*a;
    Q[3*a] = t[0] * k0 + R * K[a] * K[0];
    Q[3*a+1] = (t[0] * -K[1] + t[1]) + R * K[a] * K[1];
    Q[3*a+2] = (t[0] * -K[2] + t[2]) + R * K[a] * K[2];
  }
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      P[3*a+b] = (Q[3*a+b] + Q[3*b+a]) / 2;
  for (int j = 0; j < 3; ++j) x[j] = xp[j] + K[j] * e;
  *e_out = e;
  *S_out = S;
}

/* X = A^-1 B for 3x3 A, B (row-major): LU with partial pivoting, as LAPACK's gesv. */
static int solve3(const double* A_in, const double* B_in, double* X) {
  double A[9], B[9];
  memcpy(A, A_in, sizeof A);
  memcpy(B, B_in, sizeof B);
  for (int k = 0; k < 3; ++k) {
    int p = k;
    for (int r = k + 1; r < 3; ++r)
      if (fabs(A[3*r+k]) > fabs(A[3*p+k])) p = r;
    if (A[3*p+k] == 0) return 1;
    if (p != k)
      for (int j = 0; j < 3; ++j) {
        double s = A[3*k+j]; A[3*k+j] = A[3*p+j]; A[3*p+j] = s;
        s = B[3*k+j]; B[3*k+j] = B[3*p+j]; B[3*p+j] = s;
      }
    for (int r = k + 1; r < 3; ++r) {
      double m = A[3*r+k] / A[3*k+k];
      for (int j = k + 1; j < 3; ++j) A[3*r+j] -= m * A[3*k+j];
      for (int j = 0; j < 3; ++j) B[3*r+j] -= m * B[3*k+j];
    }
  }
  for (int j = 0; j < 3; ++j)
    for (int r = 2; r >= 0; --r) {
      double s = B[3*r+j];
      for (int i = r + 1; i < 3; ++i) s -= A[3*r+i] * X[3*i+j];
      X[3*r+j] = s / A[3*r+r];
    }
  return 0;
}

/* Channel ch filters the data Y + col[ch] * N (Y is (m, N), a row per data column) with
 * variance R[ch], density q[ch] and prior x0[ch] (k, 3), P0 (3, 3).
 * mode 0: filter: x_out, s_out (k, N, 3) filtered states and standard deviations;
 * mode 1: ll (k,), the innovations' log-likelihood from the third sample on;
 * mode 2: RTS smoother into x_out, s_out; work holds N * 9 * BLOCK doubles.
 * Channels go BLOCK at a time through each sample, so that the processor overlaps their
 * independent recursions. Returns 0, or 1 on a singular P_pred. */
#define BLOCK 8
int redyn_kalman(long N, long k, const double* c, const double* Y, const long* col,
                 const double* R, const double* q, const double* x0, const double* P0,
                 int mode, double* x_out, double* s_out, double* ll, double* work) {
  for (long c0 = 0; c0 < k; c0 += BLOCK) {
    const int nb = (int)(k - c0 < BLOCK ? k - c0 : BLOCK);
    double xp[BLOCK][3], Pp[BLOCK][9], x[BLOCK][3], P[BLOCK][9], acc[BLOCK];
    for (int b = 0; b < nb; ++b) {
      for (int j = 0; j < 3; ++j) xp[b][j] = x0[3*(c0+b)+j];
      memcpy(Pp[b], P0, sizeof Pp[b]);
      acc[b] = 0;
    }
    for (long i = 0; i < N; ++i) {
      for (int b = 0; b < nb; ++b) {
        const long ch = c0 + b;
        double e, S;
        if (i > 0) predict(c + 6*(i-1), q[ch], x[b], P[b], xp[b], Pp[b]);
        update(xp[b], Pp[b], Y[col[ch] * N + i], R[ch], x[b], P[b], &e, &S);
        if (mode == 1) {
          if (i >= 2) acc[b] -= 0.5 * (log(2 * M_PI * S) + e * e / S);
        } else if (mode == 0) {
          for (int j = 0; j < 3; ++j) {
            x_out[(ch*N+i)*3+j] = x[b][j];
            s_out[(ch*N+i)*3+j] = sqrt(P[b][4*j]);
          }
        } else {
          double* w = work + 9*(i*BLOCK+b);
          for (int j = 0; j < 3; ++j) w[j] = x[b][j];
          w[3] = P[b][0]; w[4] = P[b][1]; w[5] = P[b][2];
          w[6] = P[b][4]; w[7] = P[b][5]; w[8] = P[b][8];
        }
      }
    }
    if (mode == 1) {
      for (int b = 0; b < nb; ++b) ll[c0+b] = acc[b];
      continue;
    }
    if (mode != 2) continue;
    /* Backward pass from the last sample, where the smoother is the filter. */
    double xs[BLOCK][3], Ps[BLOCK][9];
    for (int b = 0; b < nb; ++b) {
      const long ch = c0 + b;
      memcpy(xs[b], x[b], sizeof xs[b]);
      memcpy(Ps[b], P[b], sizeof Ps[b]);
      for (int j = 0; j < 3; ++j) {
        x_out[(ch*N+N-1)*3+j] = xs[b][j];
        s_out[(ch*N+N-1)*3+j] = sqrt(Ps[b][4*j]);
      }
    }
    for (long i = N - 2; i >= 0; --i) {
      const double* ci = c + 6*i;
      const double T = ci[0], T2 = ci[1];
      for (int b = 0; b < nb; ++b) {
        const long ch = c0 + b;
        const double* w = work + 9*(i*BLOCK+b);
        double xf[3] = {w[0], w[1], w[2]};
        double Pf[9] = {w[3], w[4], w[5], w[4], w[6], w[7], w[5], w[7], w[8]};
        double xq[3], Pq[9], FPf[9], X[9], C[9], D[9], CD[9], dx[3];
        double* s = xs[b];
        double* Z = Ps[b];
        predict(ci, q[ch], xf, Pf, xq, Pq);      /* the forward pass's P_pred[i+1] */
        for (int j = 0; j < 3; ++j) {
          FPf[j] = Pf[j] + T * Pf[3+j] + T2 * Pf[6+j];
          FPf[3+j] = Pf[3+j] + T * Pf[6+j];
          FPf[6+j] = Pf[6+j];
        }
        /* Smoother gain C = P F^T P_pred^-1, from C^T = P_pred^-1 F P. */
        if (solve3(Pq, FPf, X)) return 1;
        for (int a = 0; a < 3; ++a)
          for (int j = 0; j < 3; ++j) C[3*a+j] = X[3*j+a];
        for (int j = 0; j < 3; ++j) dx[j] = s[j] - xq[j];
        for (int j = 0; j < 3; ++j)
          s[j] = xf[j] + (C[3*j] * dx[0] + C[3*j+1] * dx[1] + C[3*j+2] * dx[2]);
        for (int j = 0; j < 9; ++j) D[j] = Z[j] - Pq[j];
        for (int a = 0; a < 3; ++a)
          for (int j = 0; j < 3; ++j)
            CD[3*a+j] = C[3*a] * D[j] + C[3*a+1] * D[3+j] + C[3*a+2] * D[6+j];
        for (int a = 0; a < 3; ++a)
          for (int j = 0; j < 3; ++j)
            Z[3*a+j] = Pf[3*a+j] + (CD[3*a] * C[3*j] + CD[3*a+1] * C[3*j+1]
                                    + CD[3*a+2] * C[3*j+2]);
        for (int j = 0; j < 3; ++j) {
          x_out[(ch*N+i)*3+j] = s[j];
          s_out[(ch*N+i)*3+j] = sqrt(Z[4*j]);
        }
      }
    }
  }
  return 0;
}
"""

_FILTER, _LIKELIHOOD, _SMOOTHER = 0, 1, 2
_BLOCK = 8           # channels per pass, as BLOCK in the C


@functools.lru_cache(maxsize=1)
def _entry():
    """The compiled ``redyn_kalman``, or None without a working C compiler."""
    lib = shared_library("redyn_kalman", _SOURCE, lambda: _SOURCE)
    if lib is None:
        return None
    f = ctypes.CDLL(str(lib)).redyn_kalman
    f.restype = ctypes.c_int
    f.argtypes = ([ctypes.c_long, ctypes.c_long] + [ctypes.c_void_p] * 7 + [ctypes.c_int]
                  + [ctypes.c_void_p] * 4)
    return f


def available() -> bool:
    """Whether the compiled loop can be used (a C compiler works)."""
    return _entry() is not None


def step_constants(F: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """(N-1, 6) [T, T²/2, T³/3, T³/6, T⁴/8, T⁵/20] of the steps: the entries of F and Q/q
    (N-1, 3, 3) of ``estimate.discretize_constant_acceleration(T, 1.0)``."""
    return np.stack([F[:, 0, 1], F[:, 0, 2], Q[:, 1, 1], Q[:, 0, 2], Q[:, 0, 1], Q[:, 0, 0]],
                    axis=1)


def run(mode: str, c: np.ndarray, Y: np.ndarray, R, q, x0: np.ndarray, P0: np.ndarray,
        columns: np.ndarray | None = None):
    """One pass over data Y (N, m) with step constants c (N-1, 6): channel i filters the
    column ``columns[i]`` (default: column i) with variance R[i] [m²], jerk density q[i]
    [m²/s⁵] and prior x0[i] (k, 3), P0 (3, 3), so that one column may be filtered with
    several densities without copies.

    mode "filter" or "smoother": (x, std), each (N, k, 3); "likelihood": ll (k,).
    None without a compiler (the caller runs the reference)."""
    f = _entry()
    if f is None:
        return None
    N = Y.shape[0]
    columns = np.arange(Y.shape[1]) if columns is None else np.asarray(columns)
    k = len(columns)
    Yt = np.ascontiguousarray(np.asarray(Y, dtype=float).T)          # (m, N)
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (c, Yt)]
    arrays.append(np.ascontiguousarray(columns, dtype=np.int64))
    arrays += [np.ascontiguousarray(np.broadcast_to(a, shape), dtype=float)
               for a, shape in ((R, (k,)), (q, (k,)), (x0, (k, 3)), (P0, (3, 3)))]
    code = {"filter": _FILTER, "likelihood": _LIKELIHOOD, "smoother": _SMOOTHER}[mode]
    shape = (k, N, 3) if code != _LIKELIHOOD else (0,)
    x, std = np.empty(shape), np.empty(shape)
    ll = np.empty(k)
    work = np.empty(9 * _BLOCK * N if code == _SMOOTHER else 0)
    status = f(N, k, *[a.ctypes.data for a in arrays], code, x.ctypes.data,
               std.ctypes.data, ll.ctypes.data, work.ctypes.data)
    if status:
        raise np.linalg.LinAlgError("Singular matrix")
    for a in (ll,) if code == _LIKELIHOOD else (x, std):
        if not np.isfinite(a).all():       # never silently: name the channel and sample
            ch, i = (int(v[0]) for v in np.nonzero(~np.isfinite(a.reshape(len(a), -1))))
            where = f"channel {ch}" if code == _LIKELIHOOD else f"channel {ch}, sample {i // 3}"
            raise MeasurementError(f"the Kalman {mode} is not finite at {where} (the noise "
                                   "and jerk density are too far from the data's scale)")
    if code == _LIKELIHOOD:
        return ll
    return x.transpose(1, 0, 2), std.transpose(1, 0, 2)
