/* redyn: dense LU with partial pivoting, column-major (as CasADi writes matrices), in plain
 * C; static, included before bdf.c in the C that uses it. */
#include <math.h>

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
