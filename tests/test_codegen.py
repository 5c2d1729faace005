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
