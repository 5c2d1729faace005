"""Generated C: agrees with the VM, is cached, falls back to the VM without a compiler, reports failures."""
import os

import numpy as np
import pytest

from coopsym import CompileError
from coopsym import codegen
from coopsym.codegen import CompilerNotFoundWarning, compile_function, numeric


def test_compiled_matches_vm(thesis_model, tmp_path):
    fn = thesis_model.function("inverse_dynamics")
    c = compile_function(fn, directory=tmp_path)
    vm = numeric(fn, backend="vm")
    assert c.backend == "c" and vm.backend == "vm"
    rng = np.random.default_rng(0)
    for _ in range(5):
        args = rng.normal(size=(3, 3))
        assert np.allclose(c(*args), vm(*args), rtol=1e-14, atol=1e-14)


def test_cache_reuses_library(thesis_model, tmp_path):
    fn = thesis_model.function("mass_matrix")
    first = compile_function(fn, directory=tmp_path)
    stamp = os.stat(first.library).st_mtime_ns
    second = compile_function(fn, directory=tmp_path)
    assert second.library == first.library
    assert os.stat(second.library).st_mtime_ns == stamp  # not rebuilt
    other = compile_function(fn, directory=tmp_path, flags=("-O1", "-fPIC", "-shared"))
    assert other.library != first.library  # flags are part of the key
    assert len(list(tmp_path.glob("*.so"))) == 2


def test_no_compiler_falls_back_to_vm_with_warning(thesis_model, monkeypatch):
    monkeypatch.setattr(codegen, "find_compiler", lambda: None)
    with pytest.warns(CompilerNotFoundWarning, match="virtual machine"):
        f = compile_function(thesis_model.function("gravity"))
    assert f.backend == "vm"
    assert np.all(f(np.zeros(3)) == 0.0)


def test_compiler_failure_is_a_compile_error(thesis_model, tmp_path):
    with pytest.raises(CompileError, match="failed"):
        compile_function(thesis_model.function("gravity"), directory=tmp_path, compiler="false")


def test_batch_matches_pointwise(thesis_model, tmp_path):
    f = compile_function(thesis_model.function("jacobian"), directory=tmp_path)
    Q = np.random.default_rng(4).uniform(-3, 3, (17, 3))
    J, Ja = f.batch(Q)
    assert J.shape == (17, 6, 3) and Ja.shape == (17, 3, 3)
    for k in (0, 5, 16):
        Jk, Jak = f(Q[k])
        assert np.array_equal(J[k], Jk) and np.array_equal(Ja[k], Jak)
    fk = numeric(thesis_model.function("fk"), backend="vm")
    T, pose = fk.batch(Q)
    assert pose.shape == (17, 3) and np.allclose(pose[3], fk(Q[3])[1])


def test_input_errors_name_the_input(thesis_model):
    f = numeric(thesis_model.function("coriolis"), backend="vm")
    with pytest.raises(ValueError, match="input 'qd' expects shape"):
        f(np.zeros(3), np.zeros(4))
    with pytest.raises(TypeError, match="unknown input 'qdd'"):
        f(np.zeros(3), qdd=np.zeros(3))
    with pytest.raises(TypeError, match="missing input"):
        f(np.zeros(3))
    assert f(q=np.zeros(3), qd=np.zeros(3)).shape == (3, 3)


def test_flags_choose_the_library_and_parallel_builds_agree(tmp_path, monkeypatch):
    """Other flags build another library (the flags are in the cache key); $COOPSYM_CFLAGS replaces the default
    optimization flags; compile_functions' parallel builds give the same numbers as one at a time."""
    import casadi as ca
    import numpy as np

    from coopsym.codegen import DEFAULT_FLAGS, compile_flags, compile_function, compile_functions, default_flags

    x = ca.SX.sym("x", 3)
    fns = [ca.Function(f"flagged{k}", [x], [ca.sin(x) * (k + 1)], ["x"], ["y"]) for k in range(3)]
    o2 = compile_function(fns[0], directory=tmp_path)
    o3 = compile_function(fns[0], directory=tmp_path, flags=compile_flags("-O3", native=True))
    assert o2.library != o3.library
    assert compile_flags("-O3", native=True) == ("-O3", "-march=native", "-fPIC", "-shared")
    assert default_flags() == DEFAULT_FLAGS
    monkeypatch.setenv("COOPSYM_CFLAGS", "-O1")
    assert default_flags() == ("-O1", "-fPIC", "-shared")
    o1 = compile_function(fns[0], directory=tmp_path)
    assert o1.library not in (o2.library, o3.library)
    many = compile_functions(fns, directory=tmp_path, jobs=3)
    pts = np.random.default_rng(0).normal(size=(5, 3))
    for k, f in enumerate(many):
        assert f.backend == "c"
        np.testing.assert_allclose(f.batch(pts), np.sin(pts) * (k + 1), rtol=1e-15)
    np.testing.assert_allclose(o3.batch(pts), o1.batch(pts), rtol=1e-14)


def test_batch_into_buffers_allocates_nothing_and_agrees(tmp_path):
    """batch(..., out=output_buffers(N)) writes the same numbers into the caller's buffers (compiled and VM)."""
    import casadi as ca
    import numpy as np

    from coopsym.codegen import compile_function, numeric

    x = ca.SX.sym("x", 2)
    fn = ca.Function("buffered", [x], [ca.vertcat(ca.horzcat(x[0], x[1]), ca.horzcat(x[0] * x[1], 1.0)), x[0]],
                     ["x"], ["M", "s"])
    pts = np.random.default_rng(1).normal(size=(7, 2))
    compiled = compile_function(fn, directory=tmp_path)
    for f in (compiled, numeric(fn, backend="vm")):
        ref = f.batch(pts)
        bufs = f.output_buffers(7)
        got = f.batch(pts, out=bufs)
        for a, b in zip(got, ref):
            np.testing.assert_array_equal(a, b)
        assert np.shares_memory(got[0], bufs[0])
    with pytest.raises(ValueError, match="out: expected 2 buffers"):
        compiled.batch(pts, out=compiled.output_buffers(6))
