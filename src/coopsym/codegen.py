"""Generated numeric functions: named ``casadi.Function`` -> C code -> compiled shared library, cached on disk.

* :func:`compile_function` generates C for a Function, compiles it with the system C compiler (``$CC`` or
  ``cc``/``gcc``) and loads it back as a ``casadi.Function`` (``casadi.external``). Libraries are cached under
  ``$COOPSYM_CACHE`` (default ``~/.cache/coopsym``), keyed by a hash of the generated source, the flags, the
  compiler's version and CasADi's, and written atomically (temporary file, then rename), so a second build of
  the same function is a file lookup. With no compiler, the CasADi virtual machine is used and a
  :class:`CompilerNotFoundWarning` says so.
* :class:`NumericFunction` wraps either backend in a plain numpy call, and :meth:`NumericFunction.batch`
  evaluates many points in one call (``Function.map``), which is how numeric layers should call it: one CasADi
  call per batch, not per point.

Output shapes of a numpy call are fixed by the Function's declarations, never by the data: an (r, 1) output
comes back as a 1-D array (r,), a (1, 1) output as a float, anything else as a 2-D array — except outputs whose
name is in :data:`MATRIX_OUTPUTS` (coopsym's matrix-valued quantities: M, C, J, Y, ...), which stay 2-D even
with one row or column (a 1-DOF arm's M, a one-parameter regressor's Y).
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from .errors import CompileError, ConfigError

DEFAULT_FLAGS = ("-O2", "-fPIC", "-shared")
MATRIX_OUTPUTS = frozenset({"M", "M_dot", "C", "J", "J_dot", "J_analytic", "J_analytic_dot", "T_ee", "Y", "F_v"})


class CompilerNotFoundWarning(UserWarning):
    """No C compiler was found; CasADi's virtual machine evaluates the function instead (slower)."""


def cache_dir() -> Path:
    """Where compiled libraries are kept: ``$COOPSYM_CACHE`` or ``~/.cache/coopsym``."""
    root = os.environ.get("COOPSYM_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "coopsym")
    return Path(root)


def find_compiler() -> str | None:
    """The C compiler to use: ``$CC`` if set (and found), else ``cc``, ``gcc`` or ``clang`` on the PATH."""
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for cand in candidates:
        path = shutil.which(cand)
        if path:
            return path
    return None


_COMPILER_VERSIONS: dict[str, str] = {}


def _compiler_version(compiler: str) -> str:
    if compiler not in _COMPILER_VERSIONS:
        try:
            out = subprocess.run([compiler, "--version"], capture_output=True, text=True, timeout=30).stdout
        except (OSError, subprocess.SubprocessError):
            out = "unknown"
        _COMPILER_VERSIONS[compiler] = out.splitlines()[0] if out else "unknown"
    return _COMPILER_VERSIONS[compiler]


def generate_source(fn: ca.Function) -> str:
    """The C source CasADi generates for ``fn`` (with its entry points ``fn.name()``, ``*_work``, ...)."""
    gen = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False, "casadi_real": "double"})
    gen.add(fn)
    return gen.dump()


def _shape(sparsity: ca.Sparsity) -> tuple[int, int]:
    return sparsity.size1(), sparsity.size2()


def _to_numpy(value: ca.DM, shape: tuple[int, int], name: str) -> np.ndarray | float:
    arr = np.array(value.full() if isinstance(value, ca.DM) else value, dtype=float).reshape(shape, order="F")
    if name in MATRIX_OUTPUTS or name.startswith("T_"):
        return arr
    if shape == (1, 1):
        return float(arr[0, 0])
    if shape[1] == 1:
        return arr[:, 0]
    return arr


@dataclass(frozen=True)
class NumericFunction:
    """A compiled (or VM) function with a numpy interface.

    Attributes
    ----------
    function : casadi.Function, what is called (a compiled external, or the SX function itself)
    source : casadi.Function, the symbolic function it was generated from
    backend : 'c' or 'vm'
    library : path of the shared library, or None
    """

    function: ca.Function
    source: ca.Function
    backend: str
    library: str | None = None
    _batches: dict = field(default_factory=dict, init=False, compare=False, repr=False)

    @property
    def name(self) -> str:
        return self.source.name()

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(self.source.name_in())

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(self.source.name_out())

    def _inputs(self, args, kwargs) -> list[np.ndarray]:
        names = self.input_names
        if len(args) > len(names):
            raise TypeError(f"{self.name}: expected at most {len(names)} inputs {names}, got {len(args)}")
        values = dict(zip(names, args))
        for key, val in kwargs.items():
            if key not in names:
                raise TypeError(f"{self.name}: unknown input {key!r}; inputs are {', '.join(names)}")
            if key in values:
                raise TypeError(f"{self.name}: input {key!r} given twice")
            values[key] = val
        missing = [n for n in names if n not in values]
        if missing:
            raise TypeError(f"{self.name}: missing input(s) {', '.join(missing)}")
        out = []
        for k, n in enumerate(names):
            shape = _shape(self.source.sparsity_in(k))
            arr = np.asarray(values[n], dtype=float)
            if arr.size != shape[0] * shape[1]:
                raise ValueError(f"{self.name}: input {n!r} expects shape {shape}, got {arr.shape}")
            out.append(arr.reshape(shape) if arr.ndim == 2 else arr.reshape(shape, order="F"))
        return out

    def __call__(self, *args, **kwargs):
        """Evaluate at one point; one output returns that array, several return a tuple in output order."""
        res = self.function(*self._inputs(args, kwargs))
        if not isinstance(res, (list, tuple)):
            res = [res]
        outs = [_to_numpy(r, _shape(self.source.sparsity_out(k)), self.source.name_out(k)) for k, r in enumerate(res)]
        return outs[0] if len(outs) == 1 else tuple(outs)

    def batch(self, *args, **kwargs):
        """Evaluate at many points in one call. Each input has a leading axis of length N (rows are points);
        outputs come back as (N,) for scalars, (N, r) for columns and (N, r, c) for matrices."""
        names = self.input_names
        values = dict(zip(names, args))
        values.update(kwargs)
        arrays = [np.asarray(values[n], dtype=float) for n in names]
        count = arrays[0].shape[0]
        if count not in self._batches:
            mapped = self.source.map(count, "serial")
            self._batches[count] = mapped if self.backend == "vm" else compile_function(mapped).function
        mapped = self._batches[count]
        cols = []
        for k, (n, arr) in enumerate(zip(names, arrays)):
            r, c = _shape(self.source.sparsity_in(k))
            if arr.shape[0] != count:
                raise ValueError(f"{self.name}.batch: every input needs {count} rows; {n!r} has {arr.shape[0]}")
            # (N, r, c) -> r x (N c): the horizontal concatenation Function.map expects.
            cols.append(np.ascontiguousarray(arr.reshape(count, r, c).transpose(1, 0, 2).reshape(r, count * c)))
        res = mapped(*cols)
        if not isinstance(res, (list, tuple)):
            res = [res]
        outs = []
        for k, val in enumerate(res):
            r, c = _shape(self.source.sparsity_out(k))
            # r x (N c) -> (N, r, c): sample a's column b is column a c + b.
            arr = np.array(val.full() if isinstance(val, ca.DM) else val).reshape(r, c, count, order="F")
            arr = arr.transpose(2, 0, 1)
            name = self.source.name_out(k)
            if name in MATRIX_OUTPUTS or name.startswith("T_"):
                outs.append(arr)
            else:
                outs.append(arr[:, 0, 0] if (r, c) == (1, 1) else arr[:, :, 0] if c == 1 else arr)
        return outs[0] if len(outs) == 1 else tuple(outs)


def compile_function(fn: ca.Function, *, flags: tuple[str, ...] = DEFAULT_FLAGS,
                     directory: str | os.PathLike | None = None, compiler: str | None = None) -> NumericFunction:
    """Compile ``fn`` to a shared library (cached), or fall back to the VM with a warning if no compiler exists.

    Raises
    ------
    CompileError
        when the compiler is present but fails; the message carries its output.
    """
    cc = compiler or find_compiler()
    if cc is None:
        warnings.warn(
            f"no C compiler found (looked for $CC, cc, gcc, clang): {fn.name()} runs on the CasADi virtual machine, "
            f"which is slower; install gcc or set CC to compile",
            CompilerNotFoundWarning,
            stacklevel=2,
        )
        return NumericFunction(fn, fn, "vm")
    source = generate_source(fn)
    key = hashlib.sha256(
        "\n".join([source, " ".join(flags), _compiler_version(cc), ca.__version__]).encode()
    ).hexdigest()[:20]
    root = Path(directory) if directory is not None else cache_dir()
    root.mkdir(parents=True, exist_ok=True)
    library = root / f"{fn.name()}_{key}.so"
    if not library.exists():
        with tempfile.TemporaryDirectory(dir=root) as tmp:
            src = Path(tmp) / f"{fn.name()}.c"
            src.write_text(source)
            out = Path(tmp) / "lib.so"
            proc = subprocess.run([cc, *flags, "-o", str(out), str(src), "-lm"], capture_output=True, text=True)
            if proc.returncode != 0:
                raise CompileError(
                    f"compiling {fn.name()} with {cc} {' '.join(flags)} failed (exit {proc.returncode}):\n"
                    f"{proc.stderr[-4000:]}"
                )
            os.replace(out, library)  # atomic: a concurrent reader sees no library or the whole library
    compiled = ca.external(fn.name(), str(library))
    return NumericFunction(compiled, fn, "c", str(library))


def numeric(fn: ca.Function, *, backend: str = "c") -> NumericFunction:
    """``fn`` as a :class:`NumericFunction` on the chosen backend: ``'c'`` (compiled, cached) or ``'vm'``."""
    if backend == "vm":
        return NumericFunction(fn, fn, "vm")
    if backend == "c":
        return compile_function(fn)
    raise ConfigError(f"backend must be 'c' or 'vm', got {backend!r}")
