/* In-place kernels for the fuzzy controllers' adapted parameters (coopsym.sim.split_loop).

   A parameter block Theta (rows x cols, column-major, inside the loop state) with basis xi and coefficient c:
       U = Theta^T xi,   Theta <- Theta + xi c^T          (the Euler step of (6.7), (7.11), (7.12))
   plus the sums the laws log (||Theta||^2, and with Theta*: ||Theta - Theta*||^2, the trace
   tr((Theta - Theta*)^T (Theta_next - Theta)) and ||Theta_next - Theta*||^2), added into acc[...].

   Exact kernels keep CasADi's operation order (U_j summed over the rules from 0, sums in column-major order),
   so a loop compiled with the project's -O2 reproduces the whole-law loop bit for bit. With COOPSYM_FAST the
   reductions are vectorized (omp simd: needs -fopenmp-simd; the sums are then reassociated, so results differ
   in the last bits). Never compile with -ffast-math: the loop's divergence test needs NaN to compare false.
   Included after CasADi's generated code (casadi_real, casadi_int). */

#ifdef COOPSYM_FAST
#define COOPSYM_SIMD(clause) _Pragma(clause)
#else
#define COOPSYM_SIMD(clause)
#endif

typedef struct {
  casadi_int offset, rows, cols, norm, star, err_sq, err_rate, err_sq_next;
} coopsym_block;

/* Dense: every rule. */
static void coopsym_block_dense(const coopsym_block* b, casadi_real* z, const casadi_real* xi,
                                const casadi_real* c, casadi_real* u, casadi_real* acc, int adapt) {
  casadi_int j, k, L = b->rows;
  for (j = 0; j < b->cols; ++j) {
    casadi_real* th = z + b->offset + j * L;
    casadi_real cj = c[j], uj = 0, nr = 0;
    if (b->star >= 0) {
      const casadi_real* st = z + b->star + j * L;
      casadi_real sq = acc[b->err_sq], rt = acc[b->err_rate], sqn = 0;
      if (b->norm >= 0) nr = acc[b->norm];
      if (b->err_sq_next >= 0) sqn = acc[b->err_sq_next];
      COOPSYM_SIMD("omp simd reduction(+:uj,nr,sq,rt,sqn)")
      for (k = 0; k < L; ++k) {
        casadi_real v = th[k], e = v - st[k], nx = adapt ? v + xi[k] * cj : v, en = nx - st[k];
        uj += xi[k] * v;
        nr += v * v;
        sq += e * e;
        rt += e * (nx - v);
        sqn += en * en;
        th[k] = nx;
      }
      acc[b->err_sq] = sq;
      acc[b->err_rate] = rt;
      if (b->norm >= 0) acc[b->norm] = nr;
      if (b->err_sq_next >= 0) acc[b->err_sq_next] = sqn;
    } else if (b->norm >= 0) {
      nr = acc[b->norm];
      if (adapt) {
        COOPSYM_SIMD("omp simd reduction(+:uj,nr)")
        for (k = 0; k < L; ++k) {
          casadi_real v = th[k];
          uj += xi[k] * v;
          nr += v * v;
          th[k] = v + xi[k] * cj;
        }
      } else {
        COOPSYM_SIMD("omp simd reduction(+:uj,nr)")
        for (k = 0; k < L; ++k) {
          uj += xi[k] * th[k];
          nr += th[k] * th[k];
        }
      }
      acc[b->norm] = nr;
    } else if (adapt) {
      COOPSYM_SIMD("omp simd reduction(+:uj)")
      for (k = 0; k < L; ++k) {
        casadi_real v = th[k];
        uj += xi[k] * v;
        th[k] = v + xi[k] * cj;
      }
    } else {
      COOPSYM_SIMD("omp simd reduction(+:uj)")
      for (k = 0; k < L; ++k) uj += xi[k] * th[k];
    }
    u[j] = uj;
  }
}

/* Exact, three blocks of one shape at once, each with its own ||Theta||^2 and no Theta*: the six sums are
   independent chains, so interleaving them keeps each one's order (bit for bit, as coopsym_block_dense) and
   hides the latency of the additions. */
static void coopsym_blocks3_dense(const coopsym_block* const* b, casadi_real* z, const casadi_real* const* xi,
                                  const casadi_real* const* c, casadi_real* const* u, casadi_real* acc, int adapt) {
  casadi_int j, k, L = b[0]->rows;
  const casadi_real *x0 = xi[0], *x1 = xi[1], *x2 = xi[2];
  for (j = 0; j < b[0]->cols; ++j) {
    casadi_real *t0 = z + b[0]->offset + j * L, *t1 = z + b[1]->offset + j * L, *t2 = z + b[2]->offset + j * L;
    casadi_real c0 = c[0][j], c1 = c[1][j], c2 = c[2][j];
    casadi_real u0 = 0, u1 = 0, u2 = 0, n0 = acc[b[0]->norm], n1 = acc[b[1]->norm], n2 = acc[b[2]->norm];
    for (k = 0; k < L; ++k) {
      casadi_real v0 = t0[k], v1 = t1[k], v2 = t2[k];
      u0 += x0[k] * v0;
      u1 += x1[k] * v1;
      u2 += x2[k] * v2;
      n0 += v0 * v0;
      n1 += v1 * v1;
      n2 += v2 * v2;
      if (adapt) {
        t0[k] = v0 + x0[k] * c0;
        t1[k] = v1 + x1[k] * c1;
        t2[k] = v2 + x2[k] * c2;
      }
    }
    u[0][j] = u0;
    u[1][j] = u1;
    u[2][j] = u2;
    acc[b[0]->norm] = n0;
    acc[b[1]->norm] = n1;
    acc[b[2]->norm] = n2;
  }
}

/* The block's sums alone (no step): ||Theta||^2 into run[norm], ||Theta - Theta*||^2 into run[err_sq]. */
static void coopsym_block_sums(const coopsym_block* b, const casadi_real* z, casadi_real* run) {
  casadi_int j, k, L = b->rows;
  for (j = 0; j < b->cols; ++j) {
    const casadi_real* th = z + b->offset + j * L;
    if (b->norm >= 0) {
      casadi_real nr = run[b->norm];
      for (k = 0; k < L; ++k) nr += th[k] * th[k];
      run[b->norm] = nr;
    }
    if (b->star >= 0) {
      const casadi_real* st = z + b->star + j * L;
      casadi_real sq = run[b->err_sq];
      for (k = 0; k < L; ++k) sq += (th[k] - st[k]) * (th[k] - st[k]);
      run[b->err_sq] = sq;
    }
  }
}

/* xi of (5.3) from the inputs' memberships mu (d x kappa, input 1 first), for the fast mode: the Kronecker
   product (input 1 slowest) formed as the outer product of the first inputs' product (``tmp``, kappa^(d-h)
   entries) and the last h inputs' (``tmp`` after it, about 125 entries, so the inner loop vectorizes), with
   1 / (product of the per-input sums) folded into input 1. Equal to basis() to rounding, not bit for bit. */
static casadi_int coopsym_kron_into(casadi_int d, casadi_int kappa, const casadi_real* mu, casadi_real first,
                                    casadi_real* out) {
  casadi_int j, a, l, len = kappa;
  for (l = 0; l < kappa; ++l) out[l] = first * mu[l];
  for (j = 1; j < d; ++j) {
    for (a = len - 1; a >= 0; --a) {  /* backwards: entry a is read before any of this stage lands on it */
      casadi_real wa = out[a];
      for (l = kappa - 1; l >= 0; --l) out[a * kappa + l] = wa * mu[j * kappa + l];
    }
    len *= kappa;
  }
  return len;
}

/* xi of (5.3) exactly as basis() and casadi.kron form it: w_r = ((mu_1(l_1) mu_2(l_2)) ...) mu_d(l_d), left
   to right, divided by the product of the per-input sums (each summed from 0 in label order). */
static void coopsym_kron_exact(casadi_int d, casadi_int kappa, const casadi_real* mu, casadi_real* xi) {
  casadi_int j, l, a, len = coopsym_kron_into(d, kappa, mu, 1, xi);
  casadi_real total = 1;
  for (j = 0; j < d; ++j) {
    casadi_real s = 0;
    for (l = 0; l < kappa; ++l) s += mu[j * kappa + l];
    total *= s;
  }
  for (a = 0; a < len; ++a) xi[a] /= total;
}

/* The two factors: ``head`` (first d - h inputs, 1 / total folded in) and ``tail`` (last h inputs), h = 3 or
   fewer, at least one input in the head; returns the tail's length (the head's is kappa^d over it). */
static casadi_int coopsym_kron_factors(casadi_int d, casadi_int kappa, const casadi_real* mu, casadi_real* head,
                                       casadi_real* tail) {
  casadi_int j, l, h = d - 1 < 3 ? d - 1 : 3;
  casadi_real total = 1;
  for (j = 0; j < d; ++j) {
    casadi_real s = 0;
    for (l = 0; l < kappa; ++l) s += mu[j * kappa + l];
    total *= s;
  }
  coopsym_kron_into(d - h, kappa, mu, 1 / total, head);
  tail[0] = 1;
  return h ? coopsym_kron_into(h, kappa, mu + (d - h) * kappa, 1, tail) : 1;
}

static void coopsym_kron_basis(casadi_int d, casadi_int kappa, const casadi_real* mu, casadi_real* xi,
                               casadi_real* tmp) {
  casadi_int a, l, n_tail, n_head, L = 1;
  for (a = 0; a < d; ++a) L *= kappa;
  n_tail = coopsym_kron_factors(d, kappa, mu, tmp, tmp + L);
  n_head = L / n_tail;
  for (a = 0; a < n_head; ++a) {
    casadi_real wa = tmp[a];
    const casadi_real* tail = tmp + L;
    casadi_real* x = xi + a * n_tail;
    for (l = 0; l < n_tail; ++l) x[l] = wa * tail[l];
  }
}

/* Three outputs (the thesis's 3-joint arms), no Theta*: one pass over the block's rows, the three columns
   together, xi_r = head[a] tail[l] (r = a n_tail + l). The fast mode passes the Kronecker factors (xi formed on
   the fly, vectorized); the exact mode passes head = {1} and xi itself as the tail (1 * xi_r is xi_r), and uses
   it only for blocks without ||Theta||^2: the three U_j are still each summed over the rules in order. */
static const casadi_real coopsym_one[1] = {1};

static void coopsym_block_rows3(const coopsym_block* b, casadi_real* z, const casadi_real* head,
                                const casadi_real* tail, casadi_int n_tail, const casadi_real* c,
                                casadi_real* u, casadi_real* acc, int adapt) {
  casadi_int a, l, L = b->rows, n_head = b->rows / n_tail;
  casadi_real *t0 = z + b->offset, *t1 = t0 + L, *t2 = t1 + L;
  casadi_real c0 = adapt ? c[0] : 0, c1 = adapt ? c[1] : 0, c2 = adapt ? c[2] : 0;
  casadi_real u0 = 0, u1 = 0, u2 = 0, nr = 0;
  for (a = 0; a < n_head; ++a) {
    casadi_real ha = head[a], *p0 = t0 + a * n_tail, *p1 = t1 + a * n_tail, *p2 = t2 + a * n_tail;
    COOPSYM_SIMD("omp simd reduction(+:u0,u1,u2,nr)")
    for (l = 0; l < n_tail; ++l) {
      casadi_real x = ha * tail[l], v0 = p0[l], v1 = p1[l], v2 = p2[l];
      u0 += x * v0;
      u1 += x * v1;
      u2 += x * v2;
      nr += v0 * v0 + v1 * v1 + v2 * v2;
      p0[l] = v0 + x * c0;
      p1[l] = v1 + x * c1;
      p2[l] = v2 + x * c2;
    }
  }
  u[0] = u0;
  u[1] = u1;
  u[2] = u2;
  if (b->norm >= 0) acc[b->norm] += nr;
}

#ifdef COOPSYM_FAST
#ifndef COOPSYM_SPARSE_TAIL
#define COOPSYM_SPARSE_TAIL 2  /* inputs in a chunk: kappa^2 = 25 rows for the thesis's labels */
#endif
/* Thresholded firing, sparse: rule r = (a, l) (head product a, tail product l, r = a n_tail + l) fires when its
   strength w_r = hw[a] tw[l] reaches thr. Every membership is <= 1, so a head product below thr fires no rule
   of its chunk of n_tail rows: only the chunks with a rule that fires are visited (``heads``, their count
   returned); in a chunk the rules that do not fire get xi_r = 0 and keep their parameters. Out: the tail's
   length, 1 / (sum of the fired strengths) (the normalization of the thresholded basis), the number of rules
   fired and the threshold in force: when none fires, every rule with thr = -1 (as basis() falls back to the
   unthresholded basis). */
static casadi_int coopsym_sparse_chunks(casadi_int d, casadi_int kappa, const casadi_real* mu, casadi_real* thr,
                                        casadi_real* hw, casadi_real* tw, casadi_int* n_tail, casadi_int* heads,
                                        casadi_real* scale, casadi_real* fired) {
  casadi_int h = d - 1 < COOPSYM_SPARSE_TAIL ? d - 1 : COOPSYM_SPARSE_TAIL, n_head, a, l, n = 0;
  casadi_real st = 0, count = 0, t = *thr;
  n_head = coopsym_kron_into(d - h, kappa, mu, 1, hw);
  tw[0] = 1;
  *n_tail = h ? coopsym_kron_into(h, kappa, mu + (d - h) * kappa, 1, tw) : 1;
  for (a = 0; a < n_head; ++a) {
    casadi_real sa = 0, ca = 0, ha = hw[a];
    if (ha < t) continue;
    _Pragma("omp simd reduction(+:sa,ca)")
    for (l = 0; l < *n_tail; ++l) {
      casadi_real q = ha * tw[l];
      sa += q >= t ? q : 0;
      ca += q >= t ? 1 : 0;
    }
    if (ca > 0) {
      heads[n++] = a;
      st += sa;
      count += ca;
    }
  }
  if (n == 0) {
    *thr = -1;
    for (a = 0; a < n_head; ++a) {
      heads[n++] = a;
      for (l = 0; l < *n_tail; ++l) st += hw[a] * tw[l];
    }
    count = (casadi_real) (n_head * *n_tail);
  }
  *scale = 1 / st;
  *fired = count;
  return n;
}

/* Sparse step over the visited chunks. Running sums: run[norm] and run[err_sq] move by the visited rows'
   change; acc[err_rate] gets the trace. */
static void coopsym_block_chunks(const coopsym_block* b, casadi_real* z, const casadi_int* heads, casadi_int n_act,
                                 const casadi_real* hw, const casadi_real* tw, casadi_int n_tail, casadi_real thr,
                                 casadi_real scale, const casadi_real* c, casadi_real* u, casadi_real* acc,
                                 casadi_real* run, int adapt) {
  casadi_int j, i, l, L = b->rows;
  for (j = 0; j < b->cols; ++j) {
    casadi_real* th = z + b->offset + j * L;
    const casadi_real* st = b->star >= 0 ? z + b->star + j * L : 0;
    casadi_real cj = adapt ? c[j] : 0, uj = 0, dn = 0, dsq = 0, rt = 0;
    for (i = 0; i < n_act; ++i) {
      casadi_real ha = hw[heads[i]], *p = th + heads[i] * n_tail;
      if (st) {
        const casadi_real* s = st + heads[i] * n_tail;
        _Pragma("omp simd reduction(+:uj,dn,dsq,rt)")
        for (l = 0; l < n_tail; ++l) {
          casadi_real q = ha * tw[l], x = q >= thr ? q * scale : 0, v = p[l], nx = v + x * cj;
          casadi_real e = v - s[l], en = nx - s[l];
          uj += x * v;
          dn += nx * nx - v * v;
          dsq += en * en - e * e;
          rt += e * (nx - v);
          p[l] = nx;
        }
      } else {
        _Pragma("omp simd reduction(+:uj,dn)")
        for (l = 0; l < n_tail; ++l) {
          casadi_real q = ha * tw[l], x = q >= thr ? q * scale : 0, v = p[l], nx = v + x * cj;
          uj += x * v;
          dn += nx * nx - v * v;
          p[l] = nx;
        }
      }
    }
    if (b->norm >= 0) run[b->norm] += dn;
    if (st) {
      run[b->err_sq] += dsq;
      acc[b->err_rate] += rt;
    }
    u[j] = uj;
  }
}

/* The same, three outputs and no Theta*: one pass over each visited chunk's rows, the three columns together. */
static void coopsym_block_chunks3(const coopsym_block* b, casadi_real* z, const casadi_int* heads, casadi_int n_act,
                                  const casadi_real* hw, const casadi_real* tw, casadi_int n_tail, casadi_real thr,
                                  casadi_real scale, const casadi_real* c, casadi_real* u, casadi_real* run,
                                  int adapt) {
  casadi_int i, l, L = b->rows;
  casadi_real c0 = adapt ? c[0] : 0, c1 = adapt ? c[1] : 0, c2 = adapt ? c[2] : 0;
  casadi_real u0 = 0, u1 = 0, u2 = 0, dn = 0;
  for (i = 0; i < n_act; ++i) {
    casadi_real ha = hw[heads[i]], *p0 = z + b->offset + heads[i] * n_tail, *p1 = p0 + L, *p2 = p1 + L;
    _Pragma("omp simd reduction(+:u0,u1,u2,dn)")
    for (l = 0; l < n_tail; ++l) {
      casadi_real q = ha * tw[l], x = q >= thr ? q * scale : 0, v0 = p0[l], v1 = p1[l], v2 = p2[l];
      casadi_real n0 = v0 + x * c0, n1 = v1 + x * c1, n2 = v2 + x * c2;
      u0 += x * v0;
      u1 += x * v1;
      u2 += x * v2;
      dn += (n0 * n0 - v0 * v0) + (n1 * n1 - v1 * v1) + (n2 * n2 - v2 * v2);
      p0[l] = n0;
      p1[l] = n1;
      p2[l] = n2;
    }
  }
  u[0] = u0;
  u[1] = u1;
  u[2] = u2;
  if (b->norm >= 0) run[b->norm] += dn;
}
#endif
