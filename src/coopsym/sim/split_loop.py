"""The compiled loop of the fuzzy controllers, split around their adapted parameters Theta.

The fuzzy controllers (AFC, HIC) adapt ~10^5 parameters per arm. In the whole-law loop
(:func:`coopsym.sim.time_loop.time_loop_source`) CasADi's generated code copies Theta several times per sample (into its
work vector, into the law's result, into the next state). Here Theta stays in place in the one loop state Z, and
each sample runs

1. ``pre`` (CasADi): per arm, the sliding reference, the bases xi (or their inputs' memberships), the Euler
   coefficients c and whether the fuzzy part runs this sample (the HIC: one sample in afc_every);
2. the C kernels of :file:`fuzzy_kernels.c` on every parameter block: U = Theta^T xi and Theta += xi c^T in
   place, plus the sums the laws log;
3. ``post`` (CasADi): the torques from U, the small controller states, the RK4 plant, the log.

Modes (``kernel``):

* ``"exact"``: CasADi computes xi and the kernels keep CasADi's operation order; compiled with the project's
  flags, the run equals the whole-law loop's bit for bit (tests/test_fuzzy_kernels.py checks it against a
  stored run of the loop before the split).
* ``"fast"``: the kernel forms xi from the memberships itself and the reductions are vectorized, compiled with
  ``-O3 -march=native -fopenmp-simd`` (never ``-ffast-math``); results agree with ``"exact"`` to rounding.
  With a firing threshold the basis is *sparse*: the rules that fire are found input by input (a partial product
  of memberships is dropped as soon as it cannot reach the threshold, ``coopsym_fired_rules``) and only they are
  read and updated, Theta kept rule by rule (one short vector per rule) while the loop runs; the norms are
  running sums moved by the step's exact identities (``coopsym_rows_fired``).

The C entry ``coopsym_split_loop_<name>(n, z0, t0, dt, w, z_final, logs, stats)`` has the whole-law loop's
arguments plus ``stats`` = (rules fired, fuzzy-system evaluations, parameter rows visited).
"""
from __future__ import annotations

import ctypes
import hashlib
import platform
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from ..cache import loadable
from ..codegen import DEFAULT_FLAGS, build_library, find_compiler, no_compiler_warning
from ..control.base import DecentralizedController
from ..errors import CompileError, ConfigError

KERNELS = ("exact", "fast")
FAST_FLAGS = ("-O3", "-march=native", "-fopenmp-simd", "-fPIC", "-shared")
_KERNEL_SOURCE = Path(__file__).with_name("fuzzy_kernels.c")


@dataclass(frozen=True)
class SplitLoop:
    """A compiled split loop: ``run(z0, n, t0, dt, w)`` -> (z_final, logs) as :class:`coopsym.sim.time_loop.TimeLoop`;
    ``last_stats``: see :attr:`last_stats`."""

    name: str
    n_z: int
    n_log: int
    n_w: int
    kernel: str
    library: str
    _lib: object = field(compare=False, repr=False)
    _stats: np.ndarray = field(default_factory=lambda: np.zeros(3), compare=False, repr=False)

    @property
    def last_stats(self) -> tuple[float, float, float]:
        """(rules fired, fuzzy-system evaluations, rows visited) summed over the latest run."""
        return float(self._stats[0]), float(self._stats[1]), float(self._stats[2])

    def run(self, z0: np.ndarray, n: int, t0: float, dt: float, w) -> tuple[np.ndarray, np.ndarray]:
        z0 = np.ascontiguousarray(z0, dtype=float)
        if z0.size != self.n_z:
            raise ConfigError(f"{self.name}: initial state has {z0.size} entries, expected {self.n_z}")
        w = np.ascontiguousarray(np.atleast_1d(np.asarray(w, dtype=float)).ravel())
        if w.size != self.n_w:
            raise ConfigError(f"{self.name}: run-time parameters have {w.size} entries, expected {self.n_w}")
        z_final, logs = np.empty(self.n_z), np.empty((n, self.n_log))
        entry = getattr(self._lib, f"coopsym_split_loop_{self.name}")
        entry.restype = ctypes.c_int
        entry.argtypes = [ctypes.c_longlong, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_void_p,
                          ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        flag = entry(n, z0.ctypes.data, t0, dt, w.ctypes.data, z_final.ctypes.data, logs.ctypes.data,
                     self._stats.ctypes.data)
        if flag:
            raise CompileError(f"{self.name}: the compiled loop returned error flag {flag} (2: out of memory)")
        return z_final, logs


def build_split_loop(name: str, plant, controller: DecentralizedController, layout, finish, *, kernel: str = "exact",
                     directory=None, compiler: str | None = None) -> SplitLoop | None:
    """Compile the split loop of ``controller`` (every arm with a :class:`~coopsym.control.base.SplitLaw`) on
    ``plant``; ``finish(X, t, w, flag, taus, next_states, ctrl_logs)`` -> (Z_next, log) is the engine's end of a
    sample (plant step, divergence test, log), called here with the small states. None without a compiler."""
    if kernel not in KERNELS:
        raise ConfigError(f"kernel: expected one of {', '.join(KERNELS)}, got {kernel!r}")
    cc = compiler or find_compiler()
    if cc is None:
        no_compiler_warning(name)
        return None
    Lp = plant.layout
    X, t = ca.MX.sym("X", Lp.size), ca.MX.sym("t")
    w = ca.MX.sym("w", len(plant.parameter_nominal))
    flag = ca.MX.sym("flag")
    laws = controller.split
    smalls = [ca.MX.sym(f"small{i + 1}", sum(size for _, size in law.small)) for i, law in enumerate(laws)]
    Zs = ca.vertcat(X, *smalls, flag)
    signals = [(X[Lp.q_slices[i]], X[Lp.qd_slices[i]]) for i in range(len(laws))]

    pre_out, arms, basis_steps, n_p, n_ua, n_xb = [], [], [], 0, 0, 0
    for i, law in enumerate(laws):
        outs = law.pre(*signals[i], t, smalls[i])
        sizes = [int(o.numel()) for o in outs]
        by_casadi = _casadi_bases(law, kernel)
        bases = (law.bases if by_casadi else law.memberships)(*signals[i], t, smalls[i])
        bases = [bases] if isinstance(bases, ca.MX) else list(bases)
        xb_sizes = [int(o.numel()) for o in bases]
        basis_steps.append(ca.Function(f"{name}_bases{i + 1}", [Zs, t], [ca.vertcat(*[ca.vec(o) for o in bases])]))
        arms.append({"p": n_p, "p_sizes": sizes, "ua": n_ua, "xb": n_xb, "xb_sizes": xb_sizes,
                     "casadi_bases": by_casadi})
        n_p += sum(sizes)
        n_ua += sum(b.cols for b in law.blocks) + law.n_acc
        n_xb += sum(xb_sizes)
        pre_out += [ca.vec(o) for o in outs]
    pre_step = ca.Function(f"{name}_pre", [Zs, t], [ca.vertcat(*pre_out)])

    P, UA = ca.MX.sym("P", n_p), ca.MX.sym("UA", n_ua)
    taus, nexts, logs = [], [], []
    for i, (law, arm) in enumerate(zip(laws, arms)):
        carry = P[arm["p"] + sum(arm["p_sizes"][:-1]) : arm["p"] + sum(arm["p_sizes"])]
        off, us = arm["ua"], []
        for b in law.blocks:
            us.append(UA[off : off + b.cols])
            off += b.cols
        tau_i, small_next, log_i = law.post(*signals[i], t, smalls[i], carry, *us, UA[off : off + law.n_acc])
        taus.append(tau_i)
        nexts.append(small_next)
        logs.append(log_i)
    Z_next, log = finish(X, t, w, flag, taus, nexts, logs)
    post_step = ca.Function(f"{name}_post", [Zs, t, w, P, UA], [Z_next, log], {"cse": True})

    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_real": "double"})
    for f in (pre_step, *basis_steps, post_step):
        gen.add(f)
    source = gen.dump() + _KERNEL_SOURCE.read_text() + _loop_source(name, controller, layout, arms, pre_step,
                                                                       post_step, basis_steps, kernel)
    flags = DEFAULT_FLAGS if kernel == "exact" else FAST_FLAGS
    if kernel == "fast":  # -march=native: the CPU goes into the source, so the cache key tells CPUs apart
        source = f"/* built for: {_cpu_identity().replace('*/', '')} */\n#define COOPSYM_FAST 1\n" + source
    library = build_library(f"{name}_split", source, flags, directory, cc)
    return SplitLoop(name, layout.n_z, layout.n_log, int(w.numel()), kernel, str(library),
                     ctypes.CDLL(str(loadable(library))))


def _cpu_identity() -> str:
    """The CPU's model name and feature flags (Linux), else what the platform module says."""
    try:
        info = Path("/proc/cpuinfo").read_text()
        fields = [line.split(":", 1)[1].strip() for line in info.splitlines()
                  if line.startswith(("model name", "flags"))][:2]
        return hashlib.sha256(" | ".join(fields).encode()).hexdigest()[:16] + " " + (fields[0] if fields else "")
    except OSError:
        return platform.machine() + " " + platform.processor()


def _c_blocks(law, state: int) -> str:
    rows = [f"{{{state + b.offset}, {b.rows}, {b.cols}, {b.norm}, {state + b.star if b.star >= 0 else -1}, "
            f"{b.err_sq}, {b.err_rate}, {b.err_sq_next}}}" for b in law.blocks]
    return ", ".join(rows)


def _casadi_bases(law, kernel: str) -> bool:
    """Whether CasADi forms the bases xi (exact mode with a firing threshold: the dense masked basis) or the
    kernel does from the memberships (exactly as basis() does without a threshold, or the fast mode's way)."""
    return kernel == "exact" and law.threshold is not None


def _arm_source(name: str, i: int, law, arm: dict, kernel: str, buffers: dict) -> str:
    """The C of arm i's kernels for one sample (inside the time loop)."""
    p, ua, xb = arm["p"], arm["ua"], arm["xb"]
    basis_at = [xb + sum(arm["xb_sizes"][:b]) for b in range(len(law.bases_shape))]
    coef_at = [p + 1 + sum(arm["p_sizes"][1 : 1 + c]) for c in range(law.n_coefficients)]
    u_at = [ua + sum(b.cols for b in law.blocks[:k]) for k in range(len(law.blocks))]
    acc = ua + sum(b.cols for b in law.blocks)
    sparse = kernel == "fast" and law.threshold is not None
    running = sparse or any(b.err_sq_next >= 0 for b in law.blocks)
    lines = [f"    /* arm {i + 1} */", f"    casadi_real* acc{i} = UA + {acc};"]
    lines.append(f"    for (j = 0; j < {law.n_acc}; ++j) acc{i}[j] = 0;")
    sums = sorted({b.norm for b in law.blocks if b.norm >= 0} | {b.err_sq for b in law.blocks if b.err_sq >= 0})
    held = [f"      acc{i}[{a}] = run{i}[{a}];" for a in sums]
    lines += [f"    if (P[{p}] != 0) {{", f"      arg[0] = zs; arg[1] = &t; res[0] = XB + {xb};",
              f"      flag = {name}_bases{i + 1}(arg, res, iw, w, 0);", "      if (flag) break;"]
    if sparse:
        lines += [f"      acc{i}[{a}] = run{i}[{a}];" for a in sums]
    for b in range(len(law.bases_shape)):
        d, kappa = law.bases_shape[b]
        if arm["casadi_bases"]:
            lines.append(f"      xi{i}_{b} = XB + {basis_at[b]};")
        elif kernel == "exact":
            lines += [f"      coopsym_kron_exact({d}, {kappa}, XB + {basis_at[b]}, xi{i}_{b});"]
        elif sparse:
            lines += [f"      thr{i}_{b} = {law.threshold!r};",
                      f"      nf{i}_{b} = coopsym_fired_rules({d}, {kappa}, XB + {basis_at[b]}, &thr{i}_{b}, fi{i}_{b}, "
                      f"fw{i}_{b}, scratch_i, scratch_w, &scale{i}_{b}, &sq{i}_{b});",
                      f"      stats[0] += nf{i}_{b}; stats[1] += 1; stats[2] += nf{i}_{b};"]
        else:
            lines.append(f"      ntail{i}_{b} = coopsym_kron_factors({d}, {kappa}, XB + {basis_at[b]}, head{i}_{b}, "
                         f"tail{i}_{b});")
            if not all(_fused(blk) for blk in law.blocks if blk.basis == b):
                lines.append(f"      coopsym_kron_basis({d}, {kappa}, XB + {basis_at[b]}, xi{i}_{b}, kron_tmp);")
        if not sparse:
            lines.append(f"      stats[0] += {kappa ** d}; stats[1] += 1; stats[2] += {kappa ** d};")
    triple = kernel == "exact" and _interleaved(law.blocks)
    if triple:
        args = [f"&blocks{i}[{k}]" for k in range(3)], [f"xi{i}_{blk.basis}" for blk in law.blocks], \
            [f"P + {coef_at[blk.coefficient]}" for blk in law.blocks], [f"UA + {u_at[k]}" for k in range(3)]
        lines.append("      {")
        for label, vals in zip(("blk", "xis", "cs", "us"), args):
            kind = {"blk": "const coopsym_block*", "xis": "const casadi_real*", "cs": "const casadi_real*",
                    "us": "casadi_real*"}[label]
            lines.append(f"        {kind} {label}[3] = {{{', '.join(vals)}}};")
        lines += [f"        coopsym_blocks3_dense(blk, z, xis, cs, us, acc{i}, {int(law.adapt)});", "      }"]
    for k, blk in enumerate(() if triple else law.blocks):
        if kernel == "exact" and blk.cols == 3 and blk.norm < 0 and blk.star < 0:
            lines.append(f"      coopsym_block_rows3(&blocks{i}[{k}], z, coopsym_one, xi{i}_{blk.basis}, {blk.rows}, "
                         f"P + {coef_at[blk.coefficient]}, UA + {u_at[k]}, acc{i}, {int(law.adapt)});")
        elif sparse:
            bb = blk.basis
            star = f"star{i}_{k}" if blk.star >= 0 else "0"
            lines.append(f"      coopsym_rows_fired(&blocks{i}[{k}], rows{i}_{k}, {star}, fi{i}_{bb}, fw{i}_{bb}, "
                         f"nf{i}_{bb}, scale{i}_{bb}, sq{i}_{bb}, P + {coef_at[blk.coefficient]}, UA + {u_at[k]}, "
                         f"acc{i}, run{i}, {int(law.adapt)});")
        elif kernel == "fast" and _fused(blk):
            lines.append(f"      coopsym_block_rows3(&blocks{i}[{k}], z, head{i}_{blk.basis}, tail{i}_{blk.basis}, "
                         f"ntail{i}_{blk.basis}, P + {coef_at[blk.coefficient]}, UA + {u_at[k]}, acc{i}, "
                         f"{int(law.adapt)});")
        else:
            lines.append(f"      coopsym_block_dense(&blocks{i}[{k}], z, xi{i}_{blk.basis}, P + {coef_at[blk.coefficient]}, "
                         f"UA + {u_at[k]}, acc{i}, {int(law.adapt)});")
    for blk in law.blocks:
        if blk.err_sq_next >= 0:
            src = f"run{i}[{blk.err_sq}]" if sparse else f"acc{i}[{blk.err_sq_next}]"
            lines.append(f"      {'acc' if sparse else 'run'}{i}[{blk.err_sq_next if sparse else blk.err_sq}] = {src};")
    lines.append("    } else {")
    lines.append(f"      for (j = {ua}; j < {acc}; ++j) UA[j] = 0;")
    lines += held
    lines.append("    }")
    buffers[i] = {"running": running, "sparse": sparse}
    return "\n".join(lines)


def _interleaved(blocks) -> bool:
    """Whether the exact mode steps ``blocks`` three at once: three of one shape, each with its own ||Theta||^2
    and no Theta* (the AFC's three systems)."""
    return (len(blocks) == 3 and len({(b.rows, b.cols) for b in blocks}) == 1 and all(b.star < 0 for b in blocks)
            and len({b.norm for b in blocks}) == 3 and min(b.norm for b in blocks) >= 0)


def _fused(block) -> bool:
    """Whether the fast mode's one-pass kernel (three outputs, no Theta*) steps ``block``."""
    return block.cols == 3 and block.star < 0


def _loop_source(name, controller, layout, arms, pre, post, basis_steps, kernel) -> str:
    laws = controller.split
    offs = np.cumsum([layout.n_x, *layout.state_sizes])
    n_s = pre.nnz_in(0)
    gather, scatter, at = [], [], layout.n_x
    for i, law in enumerate(laws):
        for off, size in law.small:
            gather.append(f"    memcpy(zs + {at}, z + {offs[i] + off}, sizeof(casadi_real) * {size});")
            scatter.append(f"    memcpy(z + {offs[i] + off}, zn + {at}, sizeof(casadi_real) * {size});")
            at += size
    decls, init, frees, back, buffers, n_scratch = [], [], [], [], {}, 0
    body = "\n".join(_arm_source(name, i, law, arm, kernel, buffers) for i, (law, arm) in enumerate(zip(laws, arms)))
    tables = []
    for i, law in enumerate(laws):
        tables.append(f"static const coopsym_block blocks{i}[{len(law.blocks)}] = {{{_c_blocks(law, int(offs[i]))}}};")
        decls.append(f"  casadi_real run{i}[{max(law.n_acc, 1)}] = {{0}};")
        for b, (d, kappa) in enumerate(law.bases_shape):
            if arms[i]["casadi_bases"]:
                decls.append(f"  const casadi_real* xi{i}_{b} = 0;")
            elif kernel == "exact":
                decls.append(f"  casadi_real* xi{i}_{b} = (casadi_real*) malloc(sizeof(casadi_real) * {kappa ** d});")
                init.append(f"  if (!xi{i}_{b}) flag = 2;")
                frees.append(f"free(xi{i}_{b});")
            elif buffers[i]["sparse"]:  # the fired rules (index, strength), kappa^d + 32 (vector stores run past)
                decls += [f"  casadi_real thr{i}_{b} = 0, scale{i}_{b} = 0, sq{i}_{b} = 0;",
                          f"  casadi_int nf{i}_{b} = 0, *fi{i}_{b} = (casadi_int*) malloc(sizeof(casadi_int) * {kappa ** d + 32});",
                          f"  casadi_real* fw{i}_{b} = (casadi_real*) malloc(sizeof(casadi_real) * {kappa ** d + 32});"]
                init.append(f"  if (!fi{i}_{b} || !fw{i}_{b}) flag = 2;")
                frees.append(f"free(fi{i}_{b}); free(fw{i}_{b});")
                n_scratch = max(n_scratch, kappa ** d + 32)
            else:
                decls += [f"  casadi_real* xi{i}_{b} = (casadi_real*) malloc(sizeof(casadi_real) * {kappa ** d});",
                          f"  casadi_real head{i}_{b}[{kappa ** (d - min(d - 1, 3))}], tail{i}_{b}[{kappa ** min(d - 1, 3)}];",
                          f"  casadi_int ntail{i}_{b} = 1;"]
                init.append(f"  if (!xi{i}_{b}) flag = 2;")
                frees.append(f"free(xi{i}_{b});")
        if buffers[i]["running"]:
            init.append(f"  for (j = 0; !flag && j < {len(law.blocks)}; ++j) coopsym_block_sums(&blocks{i}[j], z, run{i});")
        if buffers[i]["sparse"]:  # Theta (and Theta*) rule by rule while the loop runs (coopsym_rows_copy)
            for k, blk in enumerate(law.blocks):
                width = (blk.cols + 3) // 4 * 4
                size = f"sizeof(casadi_real) * {blk.rows * width}"
                decls.append(f"  casadi_real* rows{i}_{k} = (casadi_real*) aligned_alloc(32, {size});")
                init.append(f"  if (!rows{i}_{k}) flag = 2;")
                init.append(f"  if (!flag) coopsym_rows_copy(&blocks{i}[{k}], blocks{i}[{k}].offset, z, rows{i}_{k}, 0);")
                back.append(f"  if (!flag) coopsym_rows_copy(&blocks{i}[{k}], blocks{i}[{k}].offset, z, rows{i}_{k}, 1);")
                frees.append(f"free(rows{i}_{k});")
                if blk.star >= 0:
                    decls.append(f"  casadi_real* star{i}_{k} = (casadi_real*) aligned_alloc(32, {size});")
                    init.append(f"  if (!star{i}_{k}) flag = 2;")
                    init.append(f"  if (!flag) coopsym_rows_copy(&blocks{i}[{k}], blocks{i}[{k}].star, z, star{i}_{k}, 0);")
                    frees.append(f"free(star{i}_{k});")
    fns = (pre, post, *basis_steps)
    sz_arg = max(*(f.sz_arg() for f in fns), 5)
    sz_res = max(*(f.sz_res() for f in fns), 2)
    sz_iw, sz_w = max(*(f.sz_iw() for f in fns), 1), max(*(f.sz_w() for f in fns), 1)
    n_xb = max(sum(sum(a["xb_sizes"]) for a in arms), 1)
    n_z, n_log = layout.n_z, layout.n_log
    max_tmp = max(2 * kappa ** d for law in laws for d, kappa in law.bases_shape)  # ample for head and tail
    if n_scratch:
        decls += [f"  casadi_int* scratch_i = (casadi_int*) malloc(sizeof(casadi_int) * {n_scratch});",
                  f"  casadi_real* scratch_w = (casadi_real*) malloc(sizeof(casadi_real) * {n_scratch});"]
        init.insert(0, "  if (!scratch_i || !scratch_w) flag = 2;")
        frees.append("free(scratch_i); free(scratch_w);")
    return f"""
#include <stdlib.h>
#include <string.h>
{chr(10).join(tables)}
CASADI_SYMBOL_EXPORT int coopsym_split_loop_{name}(casadi_int n, const casadi_real* z0, casadi_real t0,
    casadi_real dt, const casadi_real* w_in, casadi_real* z_final, casadi_real* logs, casadi_real* stats) {{
  const casadi_real* arg[{sz_arg}] = {{0}};
  casadi_real* res[{sz_res}] = {{0}};
  casadi_int* iw = (casadi_int*) malloc(sizeof(casadi_int) * {sz_iw});
  casadi_real* w = (casadi_real*) malloc(sizeof(casadi_real) * {sz_w});
  casadi_real* z = (casadi_real*) malloc(sizeof(casadi_real) * {n_z});
  casadi_real* zs = (casadi_real*) malloc(sizeof(casadi_real) * {n_s});
  casadi_real* zn = (casadi_real*) malloc(sizeof(casadi_real) * {n_s});
  casadi_real* P = (casadi_real*) malloc(sizeof(casadi_real) * {max(pre.nnz_out(0), 1)});
  casadi_real* UA = (casadi_real*) malloc(sizeof(casadi_real) * {max(post.nnz_in(4), 1)});
  casadi_real* XB = (casadi_real*) malloc(sizeof(casadi_real) * {n_xb});
  casadi_real* kron_tmp = (casadi_real*) malloc(sizeof(casadi_real) * {max_tmp});
  casadi_real t, fired = 0;
  casadi_int k, j, r;
  int flag = 0;
{chr(10).join(decls)}
  (void) r; (void) j; (void) fired;
  if (!iw || !w || !z || !zs || !zn || !P || !UA || !XB || !kron_tmp) flag = 2;
  if (!flag) memcpy(z, z0, sizeof(casadi_real) * {n_z});
{chr(10).join(init)}
  stats[0] = stats[1] = stats[2] = 0;
  for (k = 0; k < n && !flag; ++k) {{
    t = t0 + k * dt;
    memcpy(zs, z, sizeof(casadi_real) * {layout.n_x});
{chr(10).join(gather)}
    zs[{n_s - 1}] = z[{n_z - 1}];
    arg[0] = zs; arg[1] = &t; res[0] = P;
    flag = {name}_pre(arg, res, iw, w, 0);
    if (flag) break;
{body}
    arg[0] = zs; arg[1] = &t; arg[2] = w_in; arg[3] = P; arg[4] = UA;
    res[0] = zn; res[1] = logs + k * {n_log};
    flag = {name}_post(arg, res, iw, w, 0);
    memcpy(z, zn, sizeof(casadi_real) * {layout.n_x});
{chr(10).join(scatter)}
    z[{n_z - 1}] = zn[{n_s - 1}];
  }}
{chr(10).join(back)}
  if (!flag) memcpy(z_final, z, sizeof(casadi_real) * {n_z});
  free(iw); free(w); free(z); free(zs); free(zn); free(P); free(UA); free(XB); free(kron_tmp); {' '.join(frees)}
  return flag;
}}
"""
