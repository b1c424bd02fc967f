/* The hybrid's value tail in C (trajtrack.controllers.value_kernel): a tensor-product cubic
   B-spline of z = (θ̃, p̃x, Y), its gradient and Hessian from one set of basis functions, as
   the CasADi external functions trajtrack_value, jac_trajtrack_value, jac_jac_trajtrack_value
   of z (4,) = (θ̃, p̃x, Y, table). Each table (its knots per axis and its coefficients, C order)
   is copied in by trajtrack_table_register, whose id the NLP passes as z[3], a parameter, so
   one compiled NLP serves every table of its shape. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef long long int casadi_int;
#define EXPORT __attribute__ ((visibility ("default")))
#define SLOTS 4096
#define DEG 3

typedef struct { double *knots[3]; casadi_int nk[3], nc[3]; double *coeffs; } Table;
static Table *tables[SLOTS];

static double *copy(const double *src, size_t n) {
  double *dst = malloc(n * sizeof(double));
  if (dst) memcpy(dst, src, n * sizeof(double));
  return dst;
}

EXPORT void trajtrack_table_release(casadi_int id) {
  if (id < 0 || id >= SLOTS || !tables[id]) return;
  for (int d = 0; d < 3; ++d) free(tables[id]->knots[d]);
  free(tables[id]->coeffs);
  free(tables[id]);
  tables[id] = NULL;
}

/* the table's id, or -1 (no free slot, no memory, or fewer than 2·(DEG + 1) knots on an axis) */
EXPORT casadi_int trajtrack_table_register(const double *k0, casadi_int m0, const double *k1, casadi_int m1,
                                           const double *k2, casadi_int m2, const double *coeffs) {
  const double *k[3] = {k0, k1, k2};
  casadi_int m[3] = {m0, m1, m2}, id = 0;
  while (id < SLOTS && tables[id]) ++id;
  if (id == SLOTS || m0 < 2 * (DEG + 1) || m1 < 2 * (DEG + 1) || m2 < 2 * (DEG + 1)) return -1;
  Table *t = calloc(1, sizeof(Table));
  if (!t) return -1;
  tables[id] = t;
  for (int d = 0; d < 3; ++d) { t->nk[d] = m[d]; t->nc[d] = m[d] - DEG - 1; t->knots[d] = copy(k[d], m[d]); }
  t->coeffs = copy(coeffs, (size_t) (t->nc[0] * t->nc[1] * t->nc[2]));
  if (!t->knots[0] || !t->knots[1] || !t->knots[2] || !t->coeffs) { trajtrack_table_release(id); return -1; }
  return id;
}

/* the span i, t[i] <= x < t[i+1], within DEG <= i <= m - DEG - 2 (the end spans take the rest) */
static casadi_int span(const double *t, casadi_int m, double x) {
  casadi_int lo = DEG, hi = m - DEG - 2;
  if (x >= t[hi]) return hi;
  if (x <= t[lo]) return lo;
  while (hi - lo > 1) {
    casadi_int mid = (lo + hi) / 2;
    if (x < t[mid]) hi = mid; else lo = mid;
  }
  return lo;
}

/* N[k][j]: the k-th derivative (k = 0..2) of the basis functions i − 3 + j (j = 0..3) at x
   (Piegl and Tiller, The NURBS Book, algorithm A2.3); 0/0 taken as 0 at repeated knots */
static void basis(const double *t, casadi_int i, double x, double N[3][DEG + 1]) {
  double ndu[DEG + 1][DEG + 1], left[DEG + 1], right[DEG + 1], a[2][DEG + 1];
  ndu[0][0] = 1.0;
  for (int j = 1; j <= DEG; ++j) {
    left[j] = x - t[i + 1 - j];
    right[j] = t[i + j] - x;
    double saved = 0.0;
    for (int r = 0; r < j; ++r) {
      ndu[j][r] = right[r + 1] + left[j - r];
      double tmp = ndu[j][r] != 0.0 ? ndu[r][j - 1] / ndu[j][r] : 0.0;
      ndu[r][j] = saved + right[r + 1] * tmp;
      saved = left[j - r] * tmp;
    }
    ndu[j][j] = saved;
  }
  for (int j = 0; j <= DEG; ++j) N[0][j] = ndu[j][DEG];
  for (int r = 0; r <= DEG; ++r) {
    int s1 = 0, s2 = 1;
    a[0][0] = 1.0;
    for (int k = 1; k <= 2; ++k) {
      double d = 0.0;
      int rk = r - k, pk = DEG - k;
      if (r >= k) {
        a[s2][0] = ndu[pk + 1][rk] != 0.0 ? a[s1][0] / ndu[pk + 1][rk] : 0.0;
        d = a[s2][0] * ndu[rk][pk];
      }
      int j1 = rk >= -1 ? 1 : -rk, j2 = r - 1 <= pk ? k - 1 : DEG - r;
      for (int j = j1; j <= j2; ++j) {
        a[s2][j] = ndu[pk + 1][rk + j] != 0.0 ? (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][rk + j] : 0.0;
        d += a[s2][j] * ndu[rk + j][pk];
      }
      if (r <= pk) {
        a[s2][k] = ndu[pk + 1][r] != 0.0 ? -a[s1][k - 1] / ndu[pk + 1][r] : 0.0;
        d += a[s2][k] * ndu[r][pk];
      }
      N[k][r] = d;
      int swap = s1; s1 = s2; s2 = swap;
    }
  }
  for (int j = 0; j <= DEG; ++j) { N[1][j] *= DEG; N[2][j] *= DEG * (DEG - 1); }
}

/* out: the value, the gradient (3) and the Hessian's upper triangle (00, 01, 02, 11, 12, 22)
   at z; for an unknown table all NaN (CasADi's virtual machine does not stop on the 1
   returned then, so the NaN makes the solve fail) */
static int eval(const double *z, double out[10]) {
  casadi_int id = (casadi_int) z[3];
  if (id < 0 || id >= SLOTS || !tables[id]) {
    for (int k = 0; k < 10; ++k) out[k] = NAN;
    return 1;
  }
  const Table *t = tables[id];
  double B[3][3][DEG + 1];
  casadi_int s[3];
  for (int d = 0; d < 3; ++d) {
    s[d] = span(t->knots[d], t->nk[d], z[d]);
    basis(t->knots[d], s[d], z[d], B[d]);
  }
  memset(out, 0, 10 * sizeof(double));
  for (int a = 0; a <= DEG; ++a)
    for (int b = 0; b <= DEG; ++b) {
      const double *c = t->coeffs + ((s[0] - DEG + a) * t->nc[1] + (s[1] - DEG + b)) * t->nc[2] + (s[2] - DEG);
      double c0 = 0.0, c1 = 0.0, c2 = 0.0;         /* along the last axis: value, first, second derivative */
      for (int k = 0; k <= DEG; ++k) { c0 += c[k] * B[2][0][k]; c1 += c[k] * B[2][1][k]; c2 += c[k] * B[2][2][k]; }
      double u0 = B[0][0][a], u1 = B[0][1][a], u2 = B[0][2][a], v0 = B[1][0][b], v1 = B[1][1][b], v2 = B[1][2][b];
      out[0] += u0 * v0 * c0;
      out[1] += u1 * v0 * c0; out[2] += u0 * v1 * c0; out[3] += u0 * v0 * c1;
      out[4] += u2 * v0 * c0; out[5] += u1 * v1 * c0; out[6] += u1 * v0 * c1;
      out[7] += u0 * v2 * c0; out[8] += u0 * v1 * c1; out[9] += u0 * v0 * c2;
    }
  return 0;
}

/* CasADi's sparsity patterns (rows, columns, column offsets, row indices) */
static const casadi_int Z[] = {4, 1, 0, 4, 0, 1, 2, 3};                         /* z (4,) */
static const casadi_int SCALAR[] = {1, 1, 0, 1, 0};
static const casadi_int GRAD[] = {1, 4, 0, 1, 2, 3, 3, 0, 0, 0};               /* 1 × 4, the table's column empty */
static const casadi_int HESS[] = {4, 4, 0, 3, 6, 9, 9, 0, 1, 2, 0, 1, 2, 0, 1, 2};
static const casadi_int NONE[] = {4, 1, 0, 0};                                  /* 4 × 1, empty */

#define API(f, n_in, n_out, in, out)                                                                 \
  EXPORT casadi_int f##_n_in(void) { return n_in; }                                                  \
  EXPORT casadi_int f##_n_out(void) { return n_out; }                                                \
  EXPORT const casadi_int *f##_sparsity_in(casadi_int i) { return in; }                              \
  EXPORT const casadi_int *f##_sparsity_out(casadi_int i) { return out; }                            \
  EXPORT int f##_work(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w) { \
    *sz_arg = n_in; *sz_res = n_out; *sz_iw = 0; *sz_w = 0; return 0; }

API(trajtrack_value, 1, 1, Z, SCALAR)
EXPORT int trajtrack_value(const double **arg, double **res, casadi_int *iw, double *w, int mem) {
  double out[10];
  int failed = eval(arg[0], out);
  if (res[0]) res[0][0] = out[0];
  return failed;
}

/* inputs z and the value (unused); output the gradient */
API(jac_trajtrack_value, 2, 1, i == 0 ? Z : SCALAR, GRAD)
EXPORT int jac_trajtrack_value(const double **arg, double **res, casadi_int *iw, double *w, int mem) {
  double out[10];
  int failed = eval(arg[0], out);
  if (res[0]) memcpy(res[0], out + 1, 3 * sizeof(double));
  return failed;
}

/* inputs z, the value and the gradient (unused); outputs the Hessian and its (empty)
   derivative with respect to the value */
API(jac_jac_trajtrack_value, 3, 2, i == 0 ? Z : (i == 1 ? SCALAR : GRAD), i == 0 ? HESS : NONE)
EXPORT int jac_jac_trajtrack_value(const double **arg, double **res, casadi_int *iw, double *w, int mem) {
  double out[10];
  int failed = eval(arg[0], out);
  if (res[0]) {
    double h[9] = {out[4], out[5], out[6], out[5], out[7], out[8], out[6], out[8], out[9]};
    memcpy(res[0], h, 9 * sizeof(double));
  }
  return failed;
}
