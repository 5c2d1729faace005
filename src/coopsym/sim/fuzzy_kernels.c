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
#ifdef __AVX512F__
#include <immintrin.h>
#endif
/* One level of the walk below: the n partial products (ci, cw) times a level's K labels (memberships ``mj``
   sorted decreasing, ``lj`` their labels, index r K0 + l), those that can still reach t once multiplied by b
   into (ni, nw), their count returned; with ``pre`` (prefix sums of mj and of its squares), the kept products'
   sum and sum of squares into sums. Sorted, a parent's qualifying children come first: all are written and
   the count moves by those that qualify (no branch, no compaction). */
#ifdef __AVX512F__
#define COOPSYM_FIRE_AVX(G)                                                                                     \
  {                                                                                                             \
    __m512d mu[G], mub[G], tv = _mm512_set1_pd(t);                                                              \
    __m512i lab[G];                                                                                             \
    __mmask8 lanes[G];                                                                                          \
    casadi_int g;                                                                                               \
    for (g = 0; g < G; ++g) {                                                                                   \
      lanes[g] = (__mmask8) (K - 8 * g >= 8 ? 0xff : (1u << (K - 8 * g)) - 1);                                  \
      mu[g] = _mm512_maskz_loadu_pd(lanes[g], mj + 8 * g);                                                      \
      mub[g] = _mm512_mul_pd(mu[g], _mm512_set1_pd(b));                                                         \
      lab[g] = _mm512_maskz_loadu_epi64(lanes[g], lj + 8 * g);                                                  \
    }                                                                                                           \
    for (i = 0; i < n; ++i) {                                                                                   \
      __m512d w = _mm512_set1_pd(cw[i]);                                                                        \
      __m512i r = _mm512_set1_epi64(ci[i] * K0);                                                                \
      casadi_int c = 0;                                                                                         \
      for (g = 0; g < G; ++g) {                                                                                 \
        c += __builtin_popcount(_mm512_mask_cmp_pd_mask(lanes[g], _mm512_mul_pd(w, mub[g]), tv, _CMP_GE_OQ));   \
        _mm512_storeu_pd(nw + m + 8 * g, _mm512_mul_pd(w, mu[g]));                                              \
        _mm512_storeu_si512((void*) (ni + m + 8 * g), _mm512_add_epi64(r, lab[g]));                             \
      }                                                                                                         \
      if (pre) { /* four partial sums: no chain of dependent additions */                                     \
        s1[i & 3] += cw[i] * pre[c];                                                                            \
        s2[i & 3] += cw[i] * cw[i] * pre[K + 1 + c];                                                            \
      }                                                                                                         \
      m += c;                                                                                                   \
    }                                                                                                           \
  }
#endif

static casadi_int coopsym_fire_level(casadi_int K, casadi_int K0, const casadi_real* mj, const casadi_int* lj,
                                     casadi_real b, casadi_real t, const casadi_int* ci, const casadi_real* cw,
                                     casadi_int n, casadi_int* ni, casadi_real* nw, const casadi_real* pre,
                                     casadi_real* sums) {
  casadi_int i, l, m = 0;
  casadi_real s1[4] = {0, 0, 0, 0}, s2[4] = {0, 0, 0, 0};
#ifdef __AVX512F__
  if (K <= 8) COOPSYM_FIRE_AVX(1)
  else if (K <= 32) COOPSYM_FIRE_AVX(4)
  else
#endif
  for (i = 0; i < n; ++i) {
    casadi_real wi = cw[i];
    casadi_int c = 0;
    for (l = 0; l < K; ++l) {
      ni[m + l] = ci[i] * K0 + lj[l];
      nw[m + l] = wi * mj[l];
      c += wi * mj[l] * b >= t;
    }
    if (pre) {
      s1[i & 3] += wi * pre[c];
      s2[i & 3] += wi * wi * pre[K + 1 + c];
    }
    m += c;
  }
  if (pre) {
    sums[0] += (s1[0] + s1[1]) + (s1[2] + s1[3]);
    sums[1] += (s2[0] + s2[1]) + (s2[2] + s2[3]);
  }
  return m;
}

/* v[0..K-1] (K <= kappa^2) sorted decreasing into out, their labels into lab_out (insertion sort). */
static void coopsym_sort_labels(casadi_int K, const casadi_real* v, const casadi_int* lab, casadi_real* out,
                                casadi_int* lab_out) {
  casadi_int l, k;
  for (l = 0; l < K; ++l) {
    casadi_real x = v[l];
    for (k = l; k > 0 && out[k - 1] < x; --k) {
      out[k] = out[k - 1];
      lab_out[k] = lab_out[k - 1];
    }
    out[k] = x;
    lab_out[k] = lab[l];
  }
}

/* Thresholded firing, sparse: rule r = (l_1, ..., l_d) (r = sum_j l_j kappa^(d-j), input 1 slowest) fires when
   its strength w_r = mu_1(l_1) mu_2(l_2) ... mu_d(l_d) reaches thr. The rules that fire are found without
   visiting the others: the products input by input (the last two inputs as one of kappa^2 labels), a partial
   product kept only while it times the largest product of the later inputs' memberships reaches thr. The
   product is formed as ((mu_1 mu_2) ...) (mu_(d-1) mu_d), which differs from basis()'s left-to-right order in
   the last bit (a rule within an ulp of thr may fire in one and not the other). Out: the fired rules' indices
   ``idx`` and strengths ``w`` (unnormalized), their count returned; ``*scale`` = 1 / the sum of the fired w
   (the thresholded basis of (5.3) is xi_r = w_r scale) and ``*sq`` = sum of xi_r^2; ``idx2``, ``w2``: scratch;
   all four hold kappa^d + 32. When none fires: every rule, unthresholded, and thr = -1 (basis() falls back to
   the unthresholded basis). */
static casadi_int coopsym_fired_rules(casadi_int d, casadi_int kappa, const casadi_real* mu, casadi_real* thr,
                                      casadi_int* idx, casadi_real* w, casadi_int* idx2, casadi_real* w2,
                                      casadi_real* scale, casadi_real* sq) {
  casadi_int j, l, k, n = 0, levels = d >= 2 ? d - 1 : d, K[d], K0[d], at[d], lab[d * kappa + kappa * kappa];
  casadi_real sums[2] = {0, 0}, t = *thr, bound[d + 1], srt[d * kappa + kappa * kappa], pre[2 * kappa * kappa + 2];
  for (j = 0, k = 0; j < levels; ++j) {
    casadi_real v[kappa * kappa];
    casadi_int lb[kappa * kappa];
    at[j] = k;
    if (d >= 2 && j == levels - 1) {  /* the last two inputs: kappa^2 labels */
      casadi_int a, c;
      for (a = 0; a < kappa; ++a)
        for (c = 0; c < kappa; ++c) {
          v[a * kappa + c] = mu[(d - 2) * kappa + a] * mu[(d - 1) * kappa + c];
          lb[a * kappa + c] = a * kappa + c;
        }
      K[j] = K0[j] = kappa * kappa;
    } else {
      for (l = 0; l < kappa; ++l) {
        v[l] = mu[j * kappa + l];
        lb[l] = l;
      }
      K[j] = K0[j] = kappa;
    }
    coopsym_sort_labels(K[j], v, lb, srt + at[j], lab + at[j]);
    k += K[j];
  }
  bound[levels] = 1;
  for (j = levels - 1; j >= 0; --j) bound[j] = bound[j + 1] * srt[at[j]];
  pre[0] = pre[K[levels - 1] + 1] = 0;  /* the last level's prefix sums (strengths and squares) */
  for (l = 0; l < K[levels - 1]; ++l) {
    casadi_real v = srt[at[levels - 1] + l];
    pre[l + 1] = pre[l] + v;
    pre[K[levels - 1] + 2 + l] = pre[K[levels - 1] + 1 + l] + v * v;
  }
  for (;;) {
    casadi_int* ci = (levels & 1) ? idx2 : idx;  /* ping-pong, so that the last level lands in idx, w */
    casadi_real* cw = (levels & 1) ? w2 : w;
    ci[0] = 0;
    cw[0] = 1;
    n = 1;
    for (j = 0; j < levels && n; ++j) {
      casadi_int* ni = ci == idx ? idx2 : idx;
      casadi_real* nw = cw == w ? w2 : w;
      n = coopsym_fire_level(K[j], K0[j], srt + at[j], lab + at[j], bound[j + 1], t, ci, cw, n, ni, nw,
                             j == levels - 1 ? pre : 0, sums);
      ci = ni;
      cw = nw;
    }
    if (n || *thr < 0) break;
    t = -INFINITY;  /* none fires: every rule */
    *thr = -1;
  }
  *scale = 1 / sums[0];
  *sq = sums[1] / (sums[0] * sums[0]);
  return n;
}

/* The sparse kernels keep a block's Theta rule by rule (row r at rows + r W, W = cols rounded up to 4, padding
   zero): a fired rule's outputs are one short vector. Copied in at the start of a run and back at its end. */
static casadi_int coopsym_row_width(const coopsym_block* b) { return (b->cols + 3) / 4 * 4; }

static void coopsym_rows_copy(const coopsym_block* b, casadi_int from, casadi_real* z, casadi_real* rows, int back) {
  casadi_int r, j, L = b->rows, W = coopsym_row_width(b);
  for (r = 0; r < L; ++r)
    for (j = 0; j < W; ++j) {
      if (back && j < b->cols) z[from + j * L + r] = rows[r * W + j];
      else if (!back) rows[r * W + j] = j < b->cols ? z[from + j * L + r] : 0;
    }
}

/* Sparse step of a block over the n fired rules (idx, strengths xi times ``scale``; sq: the sum of the normalized
   squares), 4 columns at a time (one vector), 4 rules in flight: U_j = sum_r xi_r Theta_rj, Theta_rj += xi_r c_j
   (6.7). The logged sums move by exact identities of the step: ||Theta||^2 by 2 c_j U_j + c_j^2 sq (run[norm]);
   with Theta*, E_j = sum_r xi_r (Theta_rj - Theta*_rj): ||Theta - Theta*||^2 by 2 c_j E_j + c_j^2 sq
   (run[err_sq]), the trace by c_j E_j (acc[err_rate]). ``rows`` and ``star`` 32-byte aligned. */
typedef double coopsym_v4 __attribute__((vector_size(32)));

static void coopsym_rows_fired(const coopsym_block* b, casadi_real* rows, const casadi_real* star,
                               const casadi_int* idx, const casadi_real* xi, casadi_int n, casadi_real scale,
                               casadi_real sq, const casadi_real* c, casadi_real* u, casadi_real* acc,
                               casadi_real* run, int adapt) {
  casadi_int g, i, k, W = coopsym_row_width(b);
  casadi_real dn = 0, dsq = 0, rt = 0;
  for (g = 0; g < W; g += 4) {
    coopsym_v4 cg = {0, 0, 0, 0}, U0 = cg, U1 = cg, U2 = cg, U3 = cg, E0 = cg, E1 = cg, E2 = cg, E3 = cg;
    coopsym_v4* base = (coopsym_v4*) (rows + g);
    casadi_int w4 = W / 4;
    for (k = 0; k < 4; ++k) cg[k] = adapt && g + k < b->cols ? c[g + k] * scale : 0;
    if (star) {
      const coopsym_v4* sb = (const coopsym_v4*) (star + g);
      for (i = 0; i < n; ++i) {
        coopsym_v4 *p = base + idx[i] * w4, v = *p, e = v - sb[idx[i] * w4];
        E0 += xi[i] * e;
        U0 += xi[i] * v;
        *p = v + xi[i] * cg;
      }
    } else {
      for (i = 0; i + 4 <= n; i += 4) {
        coopsym_v4 *p0 = base + idx[i] * w4, *p1 = base + idx[i + 1] * w4, *p2 = base + idx[i + 2] * w4,
                   *p3 = base + idx[i + 3] * w4, v0 = *p0, v1 = *p1, v2 = *p2, v3 = *p3;
        U0 += xi[i] * v0;
        U1 += xi[i + 1] * v1;
        U2 += xi[i + 2] * v2;
        U3 += xi[i + 3] * v3;
        *p0 = v0 + xi[i] * cg;
        *p1 = v1 + xi[i + 1] * cg;
        *p2 = v2 + xi[i + 2] * cg;
        *p3 = v3 + xi[i + 3] * cg;
      }
      for (; i < n; ++i) {
        coopsym_v4 *p = base + idx[i] * w4, v = *p;
        U0 += xi[i] * v;
        *p = v + xi[i] * cg;
      }
    }
    U0 = ((U0 + U1) + (U2 + U3)) * scale;
    E0 = ((E0 + E1) + (E2 + E3)) * scale;
    for (k = 0; k < 4 && g + k < b->cols; ++k) {
      casadi_real ck = adapt ? c[g + k] : 0;
      u[g + k] = U0[k];
      dn += 2 * ck * U0[k] + ck * ck * sq;
      dsq += 2 * ck * E0[k] + ck * ck * sq;
      rt += ck * E0[k];
    }
  }
  if (b->norm >= 0) run[b->norm] += dn;
  if (star) {
    run[b->err_sq] += dsq;
    acc[b->err_rate] += rt;
  }
}
#endif
