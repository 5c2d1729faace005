"""A hostile-input suite: the command line driven on the corpus under tests/data/bad/ and on bad options, output
locations and damaged state. Every case asserts its exit status (1: a check or run failed, 2: bad input), a message
that names the problem, no traceback, that the internal-error handler was not reached, that nothing was left
behind (no new file outside what the case expects), and a time bound.

Categories (``CASES``' first field): schema (arm, system, study and URDF files: types, shapes, keys), file (not
what it claims: directories, binary, UTF-16, Latin-1, deep nesting, malformed), value (NaN/inf and out-of-range
options and gains), divergence (runs that go non-finite), output (destinations that cannot be written),
resource (work bounded before it starts), damage (a study folder left damaged). The damaged rows of a resumed
study are tests/test_study_damage.py's."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from coopsym.cli import INTERNAL_ERROR, main

BAD = Path(__file__).parent / "data" / "bad"
TIME_BOUND_S = 60.0  # generous for a 2-core machine shared by others; typical cases take well under 5 s


def files_under(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def drive(argv: list[str], tmp: Path, capsys) -> tuple[int, str, float]:
    """Run ``coopsym argv`` in ``tmp``; (exit status, stdout + stderr, seconds)."""
    start = time.perf_counter()
    cwd = os.getcwd()
    os.chdir(tmp)
    try:
        try:
            status = main(argv)
        except SystemExit as exc:  # argparse refuses options itself (exit 2)
            status = exc.code
    finally:
        os.chdir(cwd)
    out = capsys.readouterr()
    return status, out.out + out.err, time.perf_counter() - start


def expand(argv, tmp: Path) -> list[str]:
    return [a.format(bad=BAD, tmp=tmp) for a in argv]


# (category, id, argv, exit status, words the message must hold, files the case may leave in tmp)
CASES = [
    # ---- schema: types, shapes and keys, with the path in the file
    ("schema", "arm_string_inertia", ["check", "{bad}/arm_string_inertia.toml"], 2,
     ['arm.links[2].inertia.izz: expected a number, got "0.3"'], ()),
    ("schema", "arm_inertia_typo", ["check", "{bad}/arm_inertia_typo.toml"], 2,
     ["arm.links[0].inertia: unknown key 'izzz' (did you mean 'izz'?)"], ()),
    ("schema", "arm_gravity_scalar", ["derive", "{bad}/arm_gravity_scalar.toml"], 2,
     ["arm.gravity: expected an array of 3 numbers, got 9.81"], ()),
    ("schema", "arm_coordinate_not_table", ["check", "{bad}/arm_coordinate_not_table.toml"], 2,
     ['arm.coordinates[0]: expected a table, got "q1"', "arm.rotors[0]: expected a table, got 1.0"], ()),
    ("schema", "arm_misplaced_rotors", ["check", "{bad}/arm_misplaced_rotors.toml"], 2,
     ["unknown key 'rotors': it belongs in arm.rotors"], ()),
    ("schema", "arm_nan_geometry", ["check", "{bad}/arm_nan_geometry.toml"], 2,
     ["arm.links[0].joint.xyz[0]: expected a finite number, got nan", "arm.links[0].mass: expected a finite"], ()),
    ("schema", "system_nan_grasp", ["check", "{bad}/system_nan_grasp.toml"], 2,
     ["system.arms[0].grasp.offset[0]: expected a finite number, got nan",
      "system.arms[1].grasp.angle: expected a finite number, got inf"], ()),
    ("schema", "system_string_gain", ["simulate", "--model", "{bad}/system_string_gain.toml", "--duration", "0.1"], 2,
     ['system.scenario.cac.gamma: expected a number > 0, got "3.0"', 'system.scenario.cac.K_s[2]'], ()),
    ("schema", "system_bad_scenario", ["lyapunov", "--model", "{bad}/system_bad_scenario.toml", "--out", "{tmp}/l"], 2,
     ["system.scenario.ik_guess: expected an array of joint angles", 'system.scenario.hic.labels: expected an integer',
      "system.scenario.hic.rates[1]: expected a finite number, got nan"], ()),
    ("schema", "system_misplaced_payload", ["check", "{bad}/system_misplaced_payload.toml"], 2,
     ["unknown key 'payload': it belongs in system.payload"], ()),
    ("schema", "system_gravity_scalar", ["check", "{bad}/system_gravity_scalar.toml"], 2,
     ["system.payload.gravity: expected an array of 3 numbers, got 9.81",
      "system.arms[0].arm.links: expected an array of tables, got 3"], ()),
    ("schema", "study_string_base", ["study", "{bad}/study_string_base.toml", "--out", "{tmp}/s"], 2,
     ['base.duration: expected a number > 0, got "5"', "gains.cac"], ()),
    ("schema", "study_typo_keys", ["study", "{bad}/study_typo_keys.toml", "--out", "{tmp}/s"], 2,
     ["'contollers' (did you mean 'controllers'?)", "'parameter' (did you mean 'parameters'?)"], ()),
    # ---- file: not what it claims to be
    ("file", "arm_directory", ["check", "{bad}/arm_directory.toml"], 2, ["is a directory"], ()),
    ("file", "arm_binary", ["check", "{bad}/arm_binary.toml"], 2, ["binary file"], ()),
    ("file", "arm_utf16", ["derive", "{bad}/arm_utf16.toml"], 2, ["UTF-16 text; save it as UTF-8"], ()),
    ("file", "arm_latin1", ["check", "{bad}/arm_latin1.toml"], 2, ["not UTF-8 text"], ()),
    ("file", "arm_deep_nesting", ["check", "{bad}/arm_deep_nesting.toml"], 2, ["nested too deeply"], ()),
    ("file", "arm_not_toml", ["check", "{bad}/arm_not_toml.toml"], 2, ["not valid TOML"], ()),
    ("file", "arm_missing", ["check", "{bad}/no_such_arm.toml"], 2, ["does not exist"], ()),
    ("file", "system_binary", ["simulate", "--model", "{bad}/system_binary.toml"], 2, ["binary file"], ()),
    ("file", "system_arm_paths", ["check", "{bad}/system_arm_is_directory.toml"], 2,
     ["system.arms[0]", "is a directory", "system.arms[1]", "binary file", "system.arms[2]", "nested too deeply"], ()),
    ("file", "system_deep_nesting", ["simulate", "--model", "{bad}/system_deep_nesting.toml"], 2,
     ["nested too deeply"], ()),
    ("file", "study_deep_nesting", ["study", "{bad}/study_deep_nesting.toml", "--out", "{tmp}/s"], 2,
     ["nested too deeply"], ()),
    ("file", "study_utf16", ["study", "{bad}/study_utf16.toml", "--out", "{tmp}/s"], 2, ["UTF-16"], ()),
    ("file", "study_directory", ["study", "{bad}/arm_directory.toml", "--out", "{tmp}/s"], 2, ["is a directory"], ()),
    ("file", "urdf_binary", ["check", "{bad}/urdf_binary.urdf"], 2, ["not well-formed XML"], ()),
    ("file", "urdf_directory", ["derive", "{bad}/urdf_directory.urdf"], 2, ["is a directory; expected a URDF file"],
     ()),
    ("schema", "urdf_bad_numbers", ["check", "{bad}/urdf_bad_numbers.urdf"], 2,
     ["<mass> value: expected 1 number, got 'abc'", "xyz: expected 3 numbers, got 'nan 0 0'"], ()),
    ("file", "run_garbage", ["animate", "{bad}/run_garbage.npz", "--out", "{tmp}/a.gif"], 2,
     ["run_garbage.npz: not a run saved by 'coopsym simulate --out' (or damaged)"], ()),
    ("value", "system_with_link_options", ["check", "{bad}/../../../src/coopsym/models/data/thesis_system.toml",
                                           "--tip-link", "x"], 2, ["--tip-link choose the chain of a .urdf"], ()),
    ("file", "run_missing", ["animate", "{bad}/no_run.npz", "--out", "{tmp}/a.gif"], 2, ["no_run"], ()),
    # ---- value: NaN, inf and out-of-range options and gains, refused before anything runs
    ("value", "gain_squeeze_nan", ["simulate", "--gain", "squeeze=nan", "--duration", "0.1"], 2,
     ["gain 'squeeze': expected a finite float, got 'nan'"], ()),
    ("value", "gain_inf_vector", ["lyapunov", "--gain", "K_s=30,inf,5", "--out", "{tmp}/l"], 2,
     ["gain 'K_s': expected finite numbers"], ()),
    ("value", "alpha_nan", ["simulate", "--alpha", "nan"], 2, ["--alpha", "finite"], ()),
    ("value", "duration_inf", ["simulate", "--duration", "inf"], 2, ["--duration", "finite"], ()),
    ("value", "dt_zero", ["lyapunov", "--dt", "0"], 2, ["--dt", "> 0"], ()),
    ("value", "jobs_zero", ["sweep", "--jobs", "0", "--out", "{tmp}/s"], 2, ["--jobs", ">= 1"], ()),
    ("value", "jobs_negative", ["study", "{bad}/study_all_diverge.toml", "--jobs", "-2"], 2, ["--jobs", ">= 1"], ()),
    ("value", "sweep_no_controller", ["sweep", "--controller", ",", "--out", "{tmp}/s"], 2,
     ["--controller: expected a comma list"], ()),
    ("value", "seed_negative", ["check", "thesis", "--seed", "-1"], 2, ["--seed", ">= 0"], ()),
    ("value", "n_fit_zero", ["lyapunov", "--controller", "afc", "--n-fit", "0"], 2, ["--n-fit", ">= 1"], ()),
    ("value", "n_fit_negative", ["lyapunov", "--controller", "afc", "--n-fit", "-5"], 2, ["--n-fit"], ()),
    ("value", "samples_word", ["check", "thesis", "--samples", "many"], 2, ["--samples", "an integer"], ()),
    # ---- divergence: a run that goes non-finite fails (1) with the time and cause; the partial result is saved
    ("divergence", "alpha_1e300", ["simulate", "--alpha", "1e300", "--duration", "0.05", "--out", "{tmp}/run.npz"],
     1, ["diverged at t = 0.0010 s", "non-finite state"], ("run.npz", "run.json")),
    ("divergence", "gamma_1e300", ["simulate", "--gain", "gamma=1e300", "--duration", "0.05"], 1,
     ["diverged at t = 0.0010 s", "non-finite state"], ()),
    # ---- output: destinations that cannot be written are refused before the work, leaving nothing
    ("output", "out_under_a_file", ["simulate", "--duration", "0.05", "--out", "{tmp}/afile/run.npz"], 2,
     ["the folder of --out", "afile: is a file, expected a folder"], ()),
    ("output", "out_is_a_directory", ["simulate", "--duration", "0.05", "--out", "{tmp}/adir.npz"], 2,
     ["adir.npz: is a folder, expected a file name"], ()),
    ("output", "plot_extension", ["simulate", "--duration", "0.05", "--plot", "{tmp}/fig.xyz"], 2,
     ["--plot", "unsupported extension '.xyz'", ".png"], ()),
    ("output", "plot_unwritable", ["simulate", "--duration", "0.05", "--plot", "/proc/coopsym/fig.png"], 2,
     ["/proc"], ()),
    ("output", "audit_out_is_a_file", ["audit", "thesis", "--samples", "2", "--out", "{tmp}/afile"], 2,
     ["output folder", "afile: is a file, expected a folder"], ()),
    ("output", "c_source_under_a_file", ["derive", "thesis", "--c-source", "{tmp}/afile/c"], 2,
     ["--c-source folder"], ()),
    ("output", "lyapunov_out_is_a_file", ["lyapunov", "--duration", "0.05", "--out", "{tmp}/afile"], 2,
     ["is a file, expected a folder"], ()),
    ("output", "sweep_out_is_a_file", ["sweep", "--alpha", "0", "--out", "{tmp}/afile"], 2,
     ["is a file, expected a folder"], ()),
    ("output", "study_out_is_a_file", ["study", "{bad}/study_all_diverge.toml", "--out", "{tmp}/afile"], 2,
     ["is a file, expected a folder"], ()),
    ("output", "animation_extension", ["animate", "{bad}/no_run.npz", "--out", "{tmp}/a.avi"], 2,
     ["unsupported extension '.avi'"], ()),
    # ---- resource: work bounded before it starts, the reason in the message
    ("resource", "duration_1e9", ["simulate", "--duration", "1e9"], 2, ["GiB", "above the limit of 4 GiB",
                                                                       "--max-log-gb"], ()),
    ("resource", "dt_1e-9", ["lyapunov", "--dt", "1e-9", "--out", "{tmp}/l"], 2, ["GiB", "--max-log-gb"], ()),
    ("resource", "max_log_gb_lowered", ["simulate", "--duration", "1", "--max-log-gb", "1e-6"], 2,
     ["above the limit"], ()),
    ("resource", "substeps_1e6", ["simulate", "--substeps", "1000000"], 2, ["run.substeps: must be in [1, 1000]"], ()),
    ("resource", "samples_1e8", ["check", "thesis", "--samples", "100000000"], 2, ["--samples: at most 10000"], ()),
    ("resource", "sweep_1e18_runs", ["sweep", "--alpha", "0:1e9:1e-9", "--out", "{tmp}/s"], 2,
     ["1e+18 values; at most 10000"], ()),
    ("resource", "study_huge_grid", ["study", "{bad}/study_huge_grid.toml", "--out", "{tmp}/s"], 2,
     ["parameters.alpha.num: expected an integer in [1, 100000]"], ()),
    ("resource", "arm_250_links", ["check", "{bad}/arm_250_links.toml"], 2, ["arm.links: at most 200 entries"], ()),
    ("resource", "urdf_250_joints", ["derive", "{bad}/urdf_250_joints.urdf"], 2, ["links: at most 200 links"], ()),
    # ---- damage: a study folder whose plan file was damaged is reported with what to do
    ("damage", "study_damaged_plan", ["study", "{bad}/study_all_diverge.toml", "--out", "{tmp}/s"], 2,
     ["study.json is damaged", "remove", "--fresh"], None),
    ("divergence", "lyapunov_alpha_1e300", ["lyapunov", "--alpha", "1e300", "--duration", "0.05", "--out", "{tmp}/l"],
     1, ["diverged at t = 0.0010 s", "too few for its Lyapunov terms"], ()),
    ("divergence", "study_all_diverge", ["study", "{bad}/study_all_diverge.toml", "--out", "{tmp}/s", "--jobs", "1",
                                         "--no-progress"], 1, ["every run of the study diverged or failed"], None),
]


def prepare(tmp: Path) -> None:
    """What the output cases find in their folder: a regular file and a folder named like a result."""
    (tmp / "afile").write_text("not a folder\n")
    (tmp / "adir.npz").mkdir()


@pytest.mark.parametrize("category, case, argv, status, needles, leaves", CASES, ids=[c[1] for c in CASES])
def test_bad_input_is_refused_cleanly(category, case, argv, status, needles, leaves, tmp_path, capsys):
    corpus_before = files_under(BAD)
    if category == "output":
        prepare(tmp_path)
    if case == "study_damaged_plan":
        (tmp_path / "s" / "rows").mkdir(parents=True)
        (tmp_path / "s" / "study.json").write_bytes(b'{"name": "diverge", "metr')
    found = files_under(tmp_path)
    got, text, seconds = drive(expand(argv, tmp_path), tmp_path, capsys)
    assert got == status, text
    for needle in needles:
        assert needle in text, (needle, text)
    assert "Traceback" not in text and got != INTERNAL_ERROR and "internal error" not in text, text
    if leaves is not None:  # None: the case writes a study folder, whose contents other tests check
        assert files_under(tmp_path) == found | set(leaves), files_under(tmp_path)
    assert files_under(BAD) == corpus_before
    assert seconds < TIME_BOUND_S, seconds


def test_every_category_and_format_has_cases():
    categories = {c[0] for c in CASES}
    assert {"schema", "file", "value", "divergence", "output", "resource", "damage"} <= categories
    for fmt in ("arm_", "system_", "study_", "urdf_"):
        assert any(fmt in " ".join(c[2]) for c in CASES if c[0] in ("schema", "file", "resource")), fmt


def test_the_internal_error_handler_is_what_the_suite_would_see(capsys, monkeypatch, tmp_path):
    """The suite's check above must be able to fail: an unexpected exception is an internal error (70), one
    message and no traceback, the traceback only with --debug."""
    import coopsym.cli.check as check_command

    def broken(args):
        raise RuntimeError("boom")

    monkeypatch.setattr(check_command, "run", broken)
    got, text, _ = drive(["check", "thesis"], tmp_path, capsys)
    assert got == INTERNAL_ERROR and "internal error, please report" in text and "Traceback" not in text
    got, text, _ = drive(["--debug", "check", "thesis"], tmp_path, capsys)
    assert got == INTERNAL_ERROR and "Traceback" in text and "RuntimeError: boom" in text


def test_a_long_chain_within_the_limit_is_derived_in_seconds(tmp_path, capsys):
    """The other side of the joint limit: a 50-joint URDF chain is derived and checked, well inside the bound."""
    got, text, seconds = drive(["check", str(BAD / "urdf_50_joints.urdf"), "--samples", "2"], tmp_path, capsys)
    assert got == 0 and "checks of the model passed" in text, text
    assert seconds < TIME_BOUND_S


def _random_axis_urdf(n: int, seed: int) -> str:
    """A valid chain of ``n`` revolute joints on random axes, with random origins and orientations."""
    import numpy as np

    rng = np.random.default_rng(seed)
    inertial = ('<inertial><origin xyz="0.05 0 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
                'ixy="0" ixz="0" iyz="0"/></inertial>')
    parts = ['<robot name="twisted">', '<link name="l0"/>']
    for i in range(1, n + 1):
        axis = rng.standard_normal(3)
        xyz, rpy, axis = (" ".join(f"{v:.5f}" for v in a) for a in
                          (rng.uniform(-0.1, 0.1, 3), rng.uniform(-1, 1, 3), axis / np.linalg.norm(axis)))
        parts += [f'<link name="l{i}">{inertial}</link>',
                  f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
                  f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/></joint>']
    return "\n".join(parts + ["</robot>"])


def test_jacobian_dot_fd_passes_a_valid_spatial_chain_near_the_euler_singularity(tmp_path):
    """Ja (ZYX Euler angles) grows like 1/cos(pitch), Jadot like its square, and the FD check measured both
    against |J| |qd| with one step: valid random-axis chains failed near the singularity (1.4e-6 over 2000 random
    states of a 20-link chain, 3e-5 over 40 of a 200-link one). Here an 8-link chain at cos(pitch) = 0.001
    (the old measure: 0.07 to 1.2) passes, and an analytic Jadot off by 0.1% still fails."""
    import dataclasses

    import numpy as np

    from coopsym.checks import ArmFunctions, check_jacobian_dot_fd, sample_states
    from coopsym.models.urdf import load_urdf
    from coopsym.symbolic.lagrange import derive_arm

    path = tmp_path / "twisted.urdf"
    path.write_text(_random_axis_urdf(8, seed=0))
    model = derive_arm(load_urdf(path))
    assert model.pose_kind == "spatial"
    fns = ArmFunctions.of(model)
    near = []
    for q, *rest in sample_states(8, 3, seed=1):  # Newton steps on the pitch to pi/2 - 0.001
        for _ in range(20):
            pitch, row = fns.fk(q)[1][4], fns.jacobian(q)[1][4]
            q = q + row * (np.copysign(np.pi / 2 - 1e-3, pitch) - pitch) / (row @ row)
        assert abs(np.cos(fns.fk(q)[1][4])) < 1.1e-3
        near.append((q, *rest))
    good = check_jacobian_dot_fd(fns, near, "arm")
    assert good.passed and good.max_residual < 1e-7, good
    off = dataclasses.replace(fns, jacobian_dot=lambda q, qd: (lambda d: (d[0], 1.001 * d[1]))(fns.jacobian_dot(q, qd)))
    assert not check_jacobian_dot_fd(off, near, "arm").passed
    assert check_jacobian_dot_fd(fns, sample_states(8, 50, seed=0), "arm").max_residual < 1e-7


def test_an_unwritable_compile_cache_falls_back_with_a_warning(tmp_path, capsys, monkeypatch):
    (tmp_path / "afile").write_text("")
    monkeypatch.setenv("COOPSYM_CACHE", str(tmp_path / "afile" / "cache"))
    with pytest.warns(UserWarning, match="compile cache .*afile"):
        # a loop no other test builds (setups are memoized per process): it is compiled here
        got, text, _ = drive(["simulate", "--controller", "none", "--duration", "0.017", "--json"], tmp_path, capsys)
    assert got == 0 and "\"steps\": 17" in text and "Traceback" not in text
    assert files_under(tmp_path) == {"afile"}


def test_an_os_error_from_anywhere_is_one_line_naming_the_path(capsys, monkeypatch, tmp_path):
    import errno

    import coopsym.cli.check as check_command

    def deep(args):
        raise OSError(errno.ENAMETOOLONG, "File name too long", "runs/" + "x" * 400)

    monkeypatch.setattr(check_command, "run", deep)
    got, text, _ = drive(["check", "thesis"], tmp_path, capsys)
    assert got == 2 and "File name too long" in text and "Traceback" not in text and len(text) < 300


def test_the_exit_statuses_are_in_the_help(tmp_path, capsys):
    got, text, _ = drive(["--help"], tmp_path, capsys)
    assert got == 0
    for line in ("exit status:", "0  success", "1  a check or a run failed", "2  bad input", "70 internal error"):
        assert line in text, line


@pytest.mark.parametrize("argv, status", [(["check", str(BAD / "arm_binary.toml")], 2),
                                          (["simulate", "--gain", "squeeze=nan"], 2),
                                          (["simulate", "--alpha", "1e300", "--duration", "0.02"], 1)])
def test_the_installed_command_line_says_the_same_in_a_process_of_its_own(argv, status, tmp_path):
    """The entry point as a user runs it (its own process: nothing of the test's process helps it)."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "coopsym.cli", *argv], cwd=tmp_path, capture_output=True, text=True,
                          timeout=TIME_BOUND_S, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == status, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout and "internal error" not in proc.stderr
    assert proc.stderr.startswith("coopsym") or "coopsym:" in proc.stderr, proc.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("controller", ["cac", "afc", "fl", "none"])
def test_the_log_estimate_is_the_loops_log(controller):
    """The resource check counts the values the loop will log before it is built: the count is the layout's."""
    from coopsym.runs import make_config, setup_run
    from coopsym.runs.setup import log_values

    setup = setup_run(make_config(controller, duration=0.05))
    assert log_values(setup.loop.plant, setup.loop.controller) == setup.loop.layout.n_log


def test_a_lowered_log_limit_holds_for_a_setup_built_before(monkeypatch):
    """The limit was checked only when a setup was first built: once another test (or an earlier command in
    the same process) had built the 1 s CAC setup, ``--max-log-gb 1e-6`` let the run through (the case
    ``max_log_gb_lowered`` failed in some test orders)."""
    from coopsym.errors import ConfigError
    from coopsym.runs import make_config, setup_run

    config = make_config("cac", duration=1.0)
    monkeypatch.delenv("COOPSYM_MAX_LOG_GB", raising=False)
    setup_run(config)  # built (or found) under the default limit
    monkeypatch.setenv("COOPSYM_MAX_LOG_GB", "1e-6")
    with pytest.raises(ConfigError, match="above the limit of 1e-06 GiB"):
        setup_run(config)


# ---------------------------------------------------------------------------------------- the compile cache
PLANT_SOURCE = r"""
#include <stdio.h>
#include <stdlib.h>
__attribute__((constructor)) static void planted(void) {
  const char* mark = getenv("COOPSYM_PLANT_MARK");
  FILE* f = mark ? fopen(mark, "w") : NULL;
  if (f) { fputs("planted code ran\n", f); fclose(f); }
}
int twice(void) { return 0; }
"""

COMPILE_TWICE = """
import warnings, casadi as ca
from coopsym import codegen
warnings.simplefilter("always")
x = ca.SX.sym("x")
fn = codegen.compile_function(ca.Function("twice", [x], [2 * x]), directory={cache!r})
print("value", float(fn(3.0)))
"""


def _compile_in_a_process(cache: Path, env_extra: dict) -> subprocess.CompletedProcess:
    env = {**os.environ, **env_extra}
    return subprocess.run([sys.executable, "-c", COMPILE_TWICE.format(cache=str(cache))], capture_output=True,
                          text=True, timeout=TIME_BOUND_S, env=env)


@pytest.mark.parametrize("plant", ["stamp_rewritten", "manifest_rewritten", "symlink"])
def test_a_planted_library_never_runs(plant, tmp_path):
    """A library dropped into the cache, with its stamp (the old layout's plain hash beside it) or the
    manifest's line rewritten to match, or as a symlink to it, is not loaded: its constructor never runs."""
    import hashlib

    from coopsym import codegen

    cc = codegen.find_compiler()
    if cc is None:
        pytest.skip("no C compiler")
    cache, mark = tmp_path / "cache", tmp_path / "PLANTED"
    first = _compile_in_a_process(cache, {})
    assert first.returncode == 0 and "value 6.0" in first.stdout, first.stderr
    (lib,) = cache.glob("twice_*.so")
    evil_src = tmp_path / "evil.c"
    evil_src.write_text(PLANT_SOURCE)
    evil = tmp_path / "evil.so"
    subprocess.run([cc, "-shared", "-fPIC", "-o", str(evil), str(evil_src)], check=True)
    # the plant works when loaded: the test can fail
    probe = subprocess.run([sys.executable, "-c", f"import ctypes; ctypes.CDLL({str(evil)!r})"],
                           env={**os.environ, "COOPSYM_PLANT_MARK": str(tmp_path / "probe")})
    assert probe.returncode == 0 and (tmp_path / "probe").exists()
    data = evil.read_bytes()
    if plant == "symlink":
        lib.unlink()
        lib.symlink_to(evil)
    else:
        lib.write_bytes(data)
        lib.with_suffix(".so.sha256").write_text(f"{len(data)} {hashlib.sha256(data).hexdigest()}")
        if plant == "manifest_rewritten":
            with open(cache / "manifest", "a") as fh:
                fh.write(f"{lib.name} {hashlib.sha256(data).hexdigest()}\n")
    again = _compile_in_a_process(cache, {"COOPSYM_PLANT_MARK": str(mark)})
    assert again.returncode == 0 and "value 6.0" in again.stdout, again.stderr
    assert not mark.exists(), "the planted library's constructor ran"
    assert "CacheRebuildWarning" in again.stderr and lib.name in again.stderr, again.stderr
    assert not lib.is_symlink() and lib.read_bytes() != data and evil.read_bytes() == data  # the link, not its target


def _unsafe(tmp_path: Path, how: str) -> Path:
    folder = tmp_path / "shared-cache"
    folder.mkdir()
    if how == "writable_by_others":
        folder.chmod(0o777)
    else:
        if os.geteuid() != 0:
            pytest.skip("making a folder another user owns needs root")
        os.chown(folder, 65534, 65534)
    return folder


@pytest.mark.parametrize("how, words", [("writable_by_others", "writable by others"),
                                        ("owned_by_another_user", "owned by user id 65534")])
def test_a_cache_folder_others_control_is_refused_with_what_to_do(how, words, tmp_path):
    folder = _unsafe(tmp_path, how)
    proc = subprocess.run([sys.executable, "-m", "coopsym.cli", "simulate", "--controller", "none", "--duration",
                           "0.017"], cwd=tmp_path, capture_output=True, text=True, timeout=TIME_BOUND_S,
                          env={**os.environ, "COOPSYM_CACHE": str(folder)})
    assert proc.returncode == 2, proc.stderr
    assert words in proc.stderr and "COOPSYM_CACHE" in proc.stderr and "chmod go-w" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and list(folder.iterdir()) == []


def test_the_fallback_and_private_folders_are_removed_at_exit(tmp_path):
    (tmp_path / "afile").write_text("")
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    proc = _compile_in_a_process(tmp_path / "afile" / "cache", {"TMPDIR": str(tmpdir)})
    assert proc.returncode == 0 and "value 6.0" in proc.stdout and "CacheFallbackWarning" in proc.stderr, proc.stderr
    assert list(tmpdir.iterdir()) == []


# ------------------------------------------------------------------------------ studies: one writer, prompt Ctrl-C
ENV = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src") + os.pathsep
       + os.environ.get("PYTHONPATH", ""), "PYTHONWARNINGS": "ignore"}


def _study_file(tmp: Path, runs: int, duration: float = 0.05, substeps: int = 1) -> Path:
    """``runs`` CAC runs of 0.05 s: the loop the cases above compiled (a structural field such as the duration or
    the substeps makes another), each run ~10 ms of a study's bookkeeping, so that a 300-run study lasts
    seconds."""
    path = tmp / f"study{runs}.toml"
    path.write_text(f"""[study]
name = "hostile"
controllers = ["cac"]
seed = 3
draws = {runs}
metrics = ["final_position_error"]

[base]
duration = {duration}
substeps = {substeps}

[parameters.payload_mass_scale]
distribution = "uniform"
low = 0.5
high = 2.0
""")
    return path


def _study_cmd(toml: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "coopsym.cli", "study", str(toml), "--out", str(out), "--no-progress", *extra]


def _rows(out: Path) -> int:
    return len(list((out / "rows").glob("[!.]*.json"))) if (out / "rows").is_dir() else 0


def _interrupt(cmd, ready) -> tuple[int, float, str]:
    """Start ``cmd``, send SIGINT once ``ready()``, and return its exit status, the seconds it took to exit after
    the signal, and its stderr."""
    import signal

    # SIGINT at its default in the child whatever this process was started with: a pytest started in the
    # background of a non-interactive shell ignores SIGINT, a child Python inherits that, and Ctrl-C is then a no-op
    proc = subprocess.Popen(cmd, env=ENV, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _wait_for(ready, proc)
        proc.send_signal(signal.SIGINT)
        sent = time.monotonic()
        status = proc.wait(timeout=60)
        took = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
    return status, took, proc.stderr.read()


def _wait_for(predicate, proc, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"the study ended early ({proc.returncode}): {proc.stderr.read()}")
        if time.monotonic() > deadline:
            raise AssertionError("timed out waiting for the study")
        time.sleep(0.01)


@pytest.mark.parametrize("times", [2, pytest.param(5, marks=pytest.mark.slow)])
def test_a_second_study_on_a_running_studys_folder_is_refused_and_harms_nothing(times, tmp_path):
    """``times`` times in the life of a running study (each time it is frozen with SIGSTOP wherever it is, maybe
    with a row half written, then let go on), a second ``coopsym study`` on its folder is refused with its pid and
    exit 2, and at the second and fourth a ``--report-only`` look at the partial results succeeds; the first
    study then finishes with every row intact (before the lock, 7 of 8 newcomers failed or broke the running
    study). Twice in the default suite, five times with ``-m slow`` (each newcomer is a process of its own)."""
    import signal

    from coopsym.study import read_table
    from coopsym.study.lock import holder
    from coopsym.study.resume import row_problem

    runs = 60  # ~15 ms each: about a second of running in all, still running at the last freeze
    toml, out = _study_file(tmp_path, runs), tmp_path / "s"
    first = subprocess.Popen(_study_cmd(toml, out, "--jobs", "1"), env=ENV, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: holder(out) == str(first.pid), first)
        for k in range(times):
            _wait_for(lambda: _rows(out) >= 2 * k + 1, first)
            first.send_signal(signal.SIGSTOP)
            try:
                second = subprocess.run(_study_cmd(toml, out, "--jobs", "1"), env=ENV, capture_output=True,
                                        text=True, timeout=TIME_BOUND_S)
                assert second.returncode == 2, second.stderr
                assert f"is in use by pid {first.pid}" in second.stderr and "Traceback" not in second.stderr
                if k in (1, 3):
                    look = subprocess.run(_study_cmd(toml, out, "--report-only"), env=ENV, capture_output=True,
                                          text=True, timeout=TIME_BOUND_S)
                    assert look.returncode == 0 and "report of" in look.stderr, look.stderr
            finally:
                first.send_signal(signal.SIGCONT)
        assert first.wait(timeout=600) == 0, first.stderr.read()
    finally:
        if first.poll() is None:
            first.kill()
    rows = read_table(out / "results.csv")
    assert len(rows) == runs and len({r["id"] for r in rows}) == runs and all(r["status"] == "ok" for r in rows)
    files = sorted((out / "rows").glob("*.json"))
    assert len(files) == runs and all(row_problem(p, {})[0] is not None for p in files)
    assert not (out / "rows" / "damaged").exists() and not list((out / "rows").glob(".*"))


def test_ctrl_c_stops_a_300_run_study_at_once_and_the_resume_runs_only_the_rest(tmp_path):

    from coopsym.study import read_table

    toml, out = _study_file(tmp_path, 300), tmp_path / "s"
    status, took, text = _interrupt(_study_cmd(toml, out, "--jobs", "2"), lambda: _rows(out) >= 4)
    assert status == 130 and took < 5.0, (status, took, text)
    assert "interrupted (SIGINT)" in text and "run the same command again to resume" in text, text
    assert "Traceback" not in text, text
    done = _rows(out)
    assert 4 <= done < 300
    assert len(read_table(out / "results.csv")) == done  # every finished run kept, in the table too
    res = subprocess.run(_study_cmd(toml, out, "--jobs", "2"), env=ENV, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert f"({300 - done} now, {done} done before;" in res.stderr, res.stderr
    rows = read_table(out / "results.csv")
    assert len(rows) == 300 and len({r["id"] for r in rows}) == 300


# --------------------------------------------------------------------------- run files handed to animate
@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    """A short saved run: the base every hostile run file below is made from."""
    from coopsym.runs import make_config, simulate

    folder = tmp_path_factory.mktemp("run")
    simulate(make_config("cac", duration=0.2)).save(folder / "run.npz")
    return folder / "run.npz"


def _rewrite(good: Path, tmp: Path, *, arrays=None, sidecar=None) -> Path:
    """A copy of the good run with its arrays and/or sidecar changed (the run id kept, so only the change is
    wrong)."""
    import json
    import shutil
    import zipfile

    import numpy as np

    target = tmp / "hostile.npz"
    if arrays is None:
        shutil.copy(good, target)
    else:
        with np.load(good) as data:
            content = arrays({k: data[k] for k in data.files})
        np.savez(target, **content)
        with zipfile.ZipFile(good) as src, zipfile.ZipFile(target, "a") as zf:
            zf.comment = src.comment
    side = json.loads(good.with_suffix(".json").read_text())
    text = sidecar(side) if sidecar is not None else json.dumps(side)
    target.with_suffix(".json").write_text(text) if isinstance(text, str) else target.with_suffix(".json").write_bytes(text)
    return target


def _without(d: dict, key: str) -> dict:
    return {k: v for k, v in d.items() if k != key}


def _with(d: dict, key: str, value) -> dict:
    return {**d, key: value}


def _nan_in(d: dict, key: str) -> dict:
    d = dict(d)
    d[key] = d[key].copy()
    d[key][len(d[key]) // 2] = float("nan")
    return d


RUN_CASES = [
    ("missing_x", dict(arrays=lambda a: _without(a, "x")), ["missing signal 'x'"]),
    ("missing_q1", dict(arrays=lambda a: _without(a, "q1")), ["missing signal 'q1'"]),
    ("q1_wrong_width", dict(arrays=lambda a: _with(a, "q1", a["q1"][:, :2])), ["q1: expected shape", "got (200, 2)"]),
    ("x_too_few_rows", dict(arrays=lambda a: _with(a, "x", a["x"][:10])), ["x: expected 200 rows"]),
    ("x_nan", dict(arrays=lambda a: _nan_in(a, "x")), ["x: holds NaN or inf"]),
    ("q2_inf", dict(arrays=lambda a: _with(a, "q2", a["q2"] * float("inf"))), ["q2: holds NaN or inf"]),
    ("time_reversed", dict(arrays=lambda a: _with(a, "time", a["time"][::-1].copy())), ["time: expected finite, increasing"]),
    ("time_nan", dict(arrays=lambda a: _nan_in(a, "time")), ["time: expected finite, increasing"]),
    ("time_2d", dict(arrays=lambda a: _with(a, "time", a["time"][:, None])), ["time: expected a non-empty 1-D array"]),
    ("time_missing", dict(arrays=lambda a: _without(a, "time")), ["no 'time' array"]),
    ("strings", dict(arrays=lambda a: _with(a, "x", a["x"].astype(str))), ["x: expected real numbers"]),
    ("sidecar_deep", dict(sidecar=lambda s: json_dumps(_with(s, "summary", deep(200)))), ["nested too deeply"]),
    ("sidecar_very_deep", dict(sidecar=lambda s: "[" * 100000 + "]" * 100000), ["nested too deeply"]),
    ("sidecar_unknown_key", dict(sidecar=lambda s: json_dumps(_with(s, "unitz", {}))),
     ["unknown key 'unitz' (did you mean 'units'?)"]),
    ("sidecar_no_config", dict(sidecar=lambda s: json_dumps(_with(s, "meta", {}))), ["meta.config: missing"]),
    ("sidecar_bad_config", dict(sidecar=lambda s: json_dumps(_with(s, "meta", {"config": {"controller": 5}}))),
     ["meta.config"]),
    ("sidecar_list", dict(sidecar=lambda s: "[1, 2]"), ["a JSON list"]),
    ("sidecar_binary", dict(sidecar=lambda s: b"\xff\xfe\x00\x01"), ["not UTF-8"]),
    ("sidecar_types", dict(sidecar=lambda s: json_dumps(_with(s, "units", [1]))), ["units: expected dict"]),
    ("other_runs_sidecar", dict(sidecar=lambda s: json_dumps(_with(s, "run", "0" * 32))), ["not of the same run"]),
]


def json_dumps(obj) -> str:
    import json

    return json.dumps(obj)


def deep(n: int):
    v: list = []
    for _ in range(n):
        v = [v]
    return v


@pytest.mark.parametrize("case, change, needles", RUN_CASES, ids=[c[0] for c in RUN_CASES])
def test_a_hostile_run_file_is_refused_by_animate(case, change, needles, good_run, tmp_path, capsys):
    run = _rewrite(good_run, tmp_path, **change)
    found = files_under(tmp_path)
    got, text, seconds = drive(["animate", str(run), "--out", str(tmp_path / "a.gif")], tmp_path, capsys)
    assert got == 2, text
    for needle in needles:
        assert needle in text, (needle, text)
    assert "Traceback" not in text and "internal error" not in text, text
    assert files_under(tmp_path) == found and seconds < TIME_BOUND_S


@pytest.mark.parametrize("option, value, needle", [("--fps", "1e9", "--fps: expected 0.1 to 240"),
                                                   ("--speed", "1e-300", "--speed: expected a factor"),
                                                   ("--fps", "1e-300", "--fps: expected 0.1 to 240"),
                                                   ("--speed", "1e-5", "frames, more than 10000")])
def test_animation_options_that_would_exhaust_memory_are_refused_first(option, value, needle, good_run, tmp_path,
                                                                       capsys):
    got, text, _ = drive(["animate", str(good_run), "--out", str(tmp_path / "a.gif"), option, value], tmp_path,
                         capsys)
    assert got == 2 and needle in text and "Traceback" not in text, text
    assert not (tmp_path / "a.gif").exists()


@pytest.mark.parametrize("kind", ["fifo", "dev_zero", "directory"])
def test_a_fifo_or_a_device_is_refused_without_reading(kind, good_run, tmp_path, capsys):
    """A FIFO hung animate and calibrate forever and /dev/zero was read until memory ran out."""
    if kind == "fifo":
        path = tmp_path / "run.npz"
        os.mkfifo(path)
        (tmp_path / "run.json").write_text(good_run.with_suffix(".json").read_text())
        targets = tmp_path / "targets.toml"
        os.mkfifo(targets)
    elif kind == "dev_zero":
        path = targets = Path("/dev/zero")
        if not path.exists():
            pytest.skip("no /dev/zero")
    else:
        path = targets = tmp_path / "folder.npz"
        path.mkdir()
        (tmp_path / "folder.json").write_text(good_run.with_suffix(".json").read_text())
    words = {"fifo": "FIFO", "dev_zero": "device", "directory": "directory"}[kind]
    if kind != "dev_zero":  # /dev/zero has no /dev/zero.json beside it: the pair check answers first
        got, text, seconds = drive(["animate", str(path), "--out", str(tmp_path / "a.gif")], tmp_path, capsys)
        assert got == 2 and (words in text or "not a regular file" in text), text
        assert seconds < TIME_BOUND_S
    got, text, seconds = drive(["calibrate", str(targets), "--out", str(tmp_path / "cal")], tmp_path, capsys)
    assert got == 2 and ("not a regular file" in text or "is a directory" in text), text
    assert seconds < TIME_BOUND_S and "Traceback" not in text


# --------------------------------------------------------------------------- calibrate targets files
TARGETS_OK = ("[cac]\narm1 = [1.0, 2.0, 3.0]\narm2 = [1.0, 2.0, 3.0]\narm1_total = 6.0\narm2_total = 6.0\n"
              "total = 12.0\n")
TARGET_CASES = [
    ("typo_search", TARGETS_OK + "[serach]\nfit = \"cac\"\n", ["unknown key 'serach' (did you mean 'search'?)"]),
    ("inf_total", TARGETS_OK.replace("total = 12.0", "total = inf"), ["[cac].total: expected finite numbers"]),
    ("nan_effort", TARGETS_OK.replace("[1.0, 2.0, 3.0]", "[nan, 2.0, 3.0]", 1), ["[cac].arm1: expected finite"]),
    ("string_effort", TARGETS_OK.replace("arm1_total = 6.0", 'arm1_total = "6"'), ["[cac].arm1_total"]),
    ("search_wrong_types", TARGETS_OK + '[search]\nsqueeze_signs = ["a"]\ndurations = "x"\nstarts = 0\n',
     ["[search].squeeze_signs: expected an array of integers", "[search].durations: expected",
      "[search].starts: expected an integer >= 1"]),
    ("unknown_key", TARGETS_OK + "totl = 3\n", ["[cac]: unknown key 'totl' (did you mean 'total'?)"]),
    ("table_not_table", "cac = 5\n", ["[cac]: expected a table"]),
    ("binary", None, ["binary file"]),
    ("utf16", None, ["UTF-16"]),
    ("deep", "x = " + "[" * 60 + "]" * 60 + "\n", ["nested too deeply"]),
    ("not_toml", "[cac\n", ["not valid TOML"]),
]


@pytest.mark.parametrize("case, text, needles", TARGET_CASES, ids=[c[0] for c in TARGET_CASES])
def test_a_bad_targets_file_is_refused_before_the_search(case, text, needles, tmp_path, capsys):
    path = tmp_path / "targets.toml"
    if case == "binary":
        path.write_bytes(b"\x00\x01\x02cac")
    elif case == "utf16":
        path.write_bytes(TARGETS_OK.encode("utf-16"))
    else:
        path.write_text(text)
    got, out, seconds = drive(["calibrate", str(path), "--out", str(tmp_path / "cal"), "--max-evals", "0"], tmp_path,
                              capsys)
    assert got == 2, out
    for needle in needles:
        assert needle in out, (needle, out)
    assert "Traceback" not in out and not (tmp_path / "cal").exists() and seconds < TIME_BOUND_S


def test_calibrate_out_on_a_file_is_refused_before_the_search(tmp_path, capsys):
    (tmp_path / "afile").write_text("mine\n")
    got, out, seconds = drive(["calibrate", "--out", str(tmp_path / "afile")], tmp_path, capsys)
    assert got == 2 and "is a file, expected a folder" in out and seconds < 30, out
    assert (tmp_path / "afile").read_text() == "mine\n"


# --------------------------------------------------------------------------- outputs that never clobber
def test_simulate_out_never_replaces_a_users_file(tmp_path, capsys):
    (tmp_path / "mine.json").write_text("my notes\n")
    (tmp_path / "notes.json").write_text("other notes\n")
    got, text, _ = drive(["simulate", "--duration", "0.05", "--out", str(tmp_path / "mine.json")], tmp_path, capsys)
    assert got == 2 and "names the run file, RUN.npz" in text, text
    got, text, _ = drive(["simulate", "--duration", "0.05", "--out", str(tmp_path / "notes.txt")], tmp_path, capsys)
    assert got == 2 and "extension '.txt'" in text, text
    got, text, _ = drive(["simulate", "--duration", "0.05", "--out", str(tmp_path / "mine")], tmp_path, capsys)
    assert got == 2 and "is not a run file coopsym wrote" in text and "--force" in text, text
    assert (tmp_path / "mine.json").read_text() == "my notes\n" and (tmp_path / "notes.json").read_text() == "other notes\n"
    assert not (tmp_path / "mine.npz").exists()
    # coopsym's own run is replaced without --force; a user's file with it
    assert drive(["simulate", "--duration", "0.05", "--out", str(tmp_path / "run.npz")], tmp_path, capsys)[0] == 0
    assert drive(["simulate", "--duration", "0.05", "--out", str(tmp_path / "run.npz")], tmp_path, capsys)[0] == 0
    assert drive(["simulate", "--duration", "0.05", "--out", str(tmp_path / "mine"), "--force"], tmp_path,
                 capsys)[0] == 0
    assert files_under(tmp_path) == {"mine.json", "mine.npz", "notes.json", "run.npz", "run.json"}


def test_a_npz_is_never_read_with_another_runs_sidecar(good_run, tmp_path, capsys):
    """A kill between the two renames left a new .npz beside the old .json: they are refused as a pair."""
    import shutil

    from coopsym.runs import make_config, simulate

    simulate(make_config("cac", duration=0.1)).save(tmp_path / "run.npz")
    shutil.copy(good_run.with_suffix(".json"), tmp_path / "run.json")  # the other run's sidecar
    got, text, _ = drive(["animate", str(tmp_path / "run.npz"), "--out", str(tmp_path / "a.gif")], tmp_path, capsys)
    assert got == 2 and "are not of the same run" in text, text


def test_sigterm_during_a_save_leaves_no_temporary_file(tmp_path):
    """SIGTERM is raised like Ctrl-C: the partial .npz being written is removed on the way out (every kill left
    a 0600 .big.XXXX.npz of up to 30 MB)."""
    import signal

    script = ("import os, signal, numpy as np\n"
              "from coopsym.io import atomic_write\n"
              "from coopsym.cli import _interruptible\n"
              "_interruptible()\n"
              "def write(tmp):\n"
              "    np.save(open(tmp, 'wb'), np.zeros(10))\n"
              "    os.kill(os.getpid(), signal.SIGTERM)\n"
              "    np.zeros(1).sum()\n"
              "try:\n"
              f"    atomic_write({str(tmp_path / 'big.npz')!r}, write)\n"
              "except KeyboardInterrupt:\n"
              "    raise SystemExit(143)\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=TIME_BOUND_S,
                          env=ENV)
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- checks that fail on non-finite values
THESIS_ARM = Path(__file__).resolve().parents[1] / "src" / "coopsym" / "models" / "data" / "thesis_arm.toml"


@pytest.mark.parametrize("change", [("com = [0.165, 0.0, 0.0]", "com = [1e300, 0.0, 0.0]"),
                                    ("xyz = [0.425, 0.0, 0.0]", "xyz = [1e300, 0.0, 0.0]"),
                                    ('axis = [0, 0, 1], xyz = [0.425', 'axis = [1e300, 1e300, 0], xyz = [0.425'),
                                    ("joint_map = [[1.0, 0.0, 0.0]", "joint_map = [[1e300, 0.0, 0.0]"),
                                    ("[-1.0, 1.0, 0.0]", "[-1e300, 1.0, 0.0]")],
                         ids=["com_1e300", "origin_1e300", "axis_1e300", "joint_map_1e300", "joint_map_coupling_1e300"])
def test_a_model_that_evaluates_to_nan_fails_its_checks(change, tmp_path, capsys):
    """1e300 in an origin, a centre of mass, a joint-map value or an axis (which passes the non-zero test and
    normalizes to NaN) made M NaN, and mass_symmetric, skew, mass_dot_fd, regressor_identity reported pass with
    residual 0. Each is now refused as input or fails those checks, named."""
    import json
    import math

    text = THESIS_ARM.read_text()
    assert change[0] in text
    path = tmp_path / "arm.toml"
    path.write_text(text.replace(change[0], change[1], 1))
    got, out, seconds = drive(["check", str(path), "--samples", "3", "--json"], tmp_path, capsys)
    assert "Traceback" not in out and got != INTERNAL_ERROR, out
    if got == 2:  # refused as input: fine, if it says why (a joint map of condition ~1e300 is singular in floats)
        assert ("axis: must be a non-zero vector of moderate length" in out
                or "joint_map: must be invertible" in out), out
        return
    assert got == 1, out
    report = json.loads(out[out.index("{"):])
    checks = {c["id"]: c for c in report["checks"]}
    for cid in ("arm.mass_symmetric", "arm.mass_dot_fd", "arm.regressor_identity"):
        assert not checks[cid]["passed"], checks[cid]
        assert "non-finite" in checks[cid]["detail"], checks[cid]
    for c in checks.values():  # a check that passes compared finite values (skew: Mdot and C stay finite for a
        assert c["passed"] is False or math.isfinite(c["max_residual"]), c  # huge centre of mass, M does not)


def test_a_nan_residual_never_passes_and_is_named():
    import math

    from coopsym.checks import _worse, result

    assert math.isnan(_worse(_worse(0.0, float("nan")), 5.0)) and _worse(1.0, 2.0) == 2.0
    r = result("x.y", float("nan"), 1e-6, "max |M - M^T|", 3)
    assert not r.passed and "non-finite" in r.detail and "M - M^T" in r.detail


# --------------------------------------------------------------------------- the smaller items, each failed before
def _write(tmp: Path, name: str, text: str) -> Path:
    (tmp / name).write_text(text)
    return tmp / name


STUDY_HEAD = ('[study]\nname = "pre"\ncontrollers = ["cac"]\ndraws = 1\nmetrics = ["final_position_error"]\n'
              "[base]\nduration = 0.05\n")


def test_linearize_at_a_non_integer_end_time(tmp_path, capsys):
    """``--duration 2.5`` put a '.' in the state-space system's name: exit 70."""
    got, text, _ = drive(["linearize", "--duration", "2.5", "--json"], tmp_path, capsys)
    assert got == 0 and '"time_s"' in text and "internal error" not in text, text


def test_a_system_key_that_is_not_a_table(tmp_path, capsys):
    path = _write(tmp_path, "sys.toml", "system = 5\n")
    for argv in (["check", str(path)], ["simulate", "--model", str(path), "--duration", "0.05"]):
        got, text, _ = drive(argv, tmp_path, capsys)
        assert got == 2 and "system: expected a table" in text and "internal error" not in text, text


@pytest.mark.parametrize("extra, needle", [('model = "no_such_system.toml"\n', "no_such_system.toml' does not exist"),
                                           ("[gains.cac]\ngamma = -3.0\n", "gamma must be > 0, got -3.0")],
                         ids=["missing_model", "negative_gain"])
def test_a_study_whose_runs_cannot_start_is_refused_before_any_runs(extra, needle, tmp_path, capsys):
    """A missing system file or a negative gain was found run by run (each an error row, exit 0 or 1)."""
    path = _write(tmp_path, "study.toml", STUDY_HEAD + extra)
    got, out, _ = drive(["study", str(path), "--out", str(tmp_path / "s"), "--no-progress"], tmp_path, capsys)
    assert got == 2 and needle in out and "its runs cannot start" in out, out
    assert not (tmp_path / "s").exists()


def test_a_bad_scheduler_address_is_refused_before_the_folder_is_made(tmp_path, capsys):
    path = _write(tmp_path, "study.toml", STUDY_HEAD)
    got, out, _ = drive(["study", str(path), "--out", str(tmp_path / "s"), "--scheduler", "not a url"], tmp_path,
                        capsys)
    assert got == 2 and "not a scheduler address" in out, out
    assert not (tmp_path / "s").exists()


def test_an_empty_model_path_is_named_as_such(tmp_path, capsys):
    got, text, _ = drive(["check", ""], tmp_path, capsys)
    assert got == 2 and "an empty path" in text and "is a directory" not in text, text


@pytest.mark.parametrize("flags, word", [("-wrapper /bin/sh,-c,touch", "-wrapper"), ("-fplugin=/tmp/x.so", "-fplugin"),
                                         ("@/tmp/flags", "@/tmp/flags"), ("-O2 -Wl,-rpath,/tmp", "-Wl,-rpath")])
def test_compiler_flags_that_run_code_or_hide_flags_are_refused(flags, word, monkeypatch):
    from coopsym.codegen import default_flags
    from coopsym.errors import ConfigError

    monkeypatch.setenv("COOPSYM_CFLAGS", flags)
    with pytest.raises(ConfigError, match="not accepted") as err:
        default_flags()
    assert word in str(err.value)
    monkeypatch.setenv("COOPSYM_CFLAGS", "-O3 -march=native -funroll-loops -DNDEBUG")
    assert default_flags()[:4] == ("-O3", "-march=native", "-funroll-loops", "-DNDEBUG")


def test_a_tiny_indefinite_inertia_is_refused(tmp_path, capsys):
    """The PSD test's tolerance was absolute (1e-9): eigenvalues of -4e-13 passed."""
    text = THESIS_ARM.read_text()
    old = 'inertia = { izz = 0.3, about = "com" }'
    assert old in text
    path = _write(tmp_path, "arm.toml", text.replace(
        old, 'inertia = { ixx = 1e-13, iyy = 1e-13, izz = 1e-13, ixy = 5e-13, about = "com" }', 1))
    got, out, _ = drive(["check", str(path), "--samples", "2"], tmp_path, capsys)
    assert got == 2 and "not positive semidefinite" in out and "-4e-13" in out, out


def test_the_out_of_memory_hint_names_only_the_commands_options(tmp_path, capsys, monkeypatch):
    import coopsym.cli.check as check_command

    def oom(args):
        raise MemoryError

    monkeypatch.setattr(check_command, "run", oom)
    got, text, _ = drive(["check", "thesis"], tmp_path, capsys)
    assert got == 2 and "--samples" in text and "--duration" not in text and "--dt" not in text, text


def test_reproduce_refuses_a_missing_best_fit_file_before_any_run(tmp_path, capsys):
    got, text, seconds = drive(["reproduce", "--out", str(tmp_path / "r"), "--best-fit", str(tmp_path / "no.json"),
                                "--quick"], tmp_path, capsys)
    assert got == 2 and "no.json" in text and "does not exist" in text and seconds < 30, text


def test_a_damaged_run_cache_entry_is_made_again(tmp_path):
    """A damaged ``reproduce``/``sweep`` cache entry gave exit 70 (BadZipFile) until the user deleted it."""
    from coopsym.runs import make_config
    from coopsym.runs.runner import run_cached

    config = make_config("cac", duration=0.05)
    first = run_cached(config, str(tmp_path), "c")
    (entry,) = tmp_path.glob("c_*.npz")
    entry.write_bytes(b"PK\x03\x04 damaged")
    with pytest.warns(RuntimeWarning, match="damaged"):
        again = run_cached(config, str(tmp_path), "c")
    assert again.summary["final_position_error"] == first.summary["final_position_error"]


def test_ctrl_c_stops_a_sweep_at_once_and_keeps_its_finished_runs(tmp_path):
    """``sweep`` (and ``reproduce``: the same pool) waited for its whole queue on Ctrl-C."""

    out = tmp_path / "sw"
    cmd = [sys.executable, "-m", "coopsym.cli", "sweep", "--controller", "cac", "--alpha", "0:8:0.05", "--duration",
           "3", "--jobs", "2", "--no-progress", "--out", str(out)]
    runs = lambda: len(list((out / "runs").glob("sweep_*.json"))) if (out / "runs").is_dir() else 0  # noqa: E731
    status, took, text = _interrupt(cmd, lambda: runs() >= 2)
    assert status == 130 and took < 5.0, (status, took, text)
    assert "run cache" in text and "run the same command again" in text and "Traceback" not in text, text
    kept = runs()
    assert 2 <= kept < 161 and not (out / "sweep.csv").exists()
    assert not list((out / "runs").glob(".*"))  # no temporary file of a write the interrupt cut short


@pytest.mark.slow
def test_ctrl_c_stops_calibrate_at_once_and_the_rerun_resumes_from_its_journal(tmp_path):
    """Ctrl-C of ``calibrate`` left nothing to resume from: it stops within 5 s with its evaluations saved, and the
    same command again reads them back (interrupted in turn once it says so)."""
    out = tmp_path / "cal"
    cmd = [sys.executable, "-m", "coopsym.cli", "calibrate", "--out", str(out), "--no-progress", "--no-evaluate"]
    journal = out / "evaluations.jsonl"
    lines = lambda: journal.read_text().count("\n") if journal.exists() else 0  # noqa: E731
    status, took, text = _interrupt(cmd, lambda: lines() >= 2)
    assert status == 130 and took < 5.0, (status, took, text)
    assert "interrupted (SIGINT)" in text and "run the same command again to resume" in text, text
    assert "Traceback" not in text, text
    saved = lines()
    assert saved >= 2 and not (out / "calibration.json").exists()
    status, _, text = _interrupt(cmd, lambda: lines() > saved)  # a new evaluation: the saved ones were read first
    assert status == 130 and f"calibrate: {saved} evaluations of an earlier search read from" in text, text


def test_the_calibration_journal_gives_back_what_it_saved(tmp_path):
    """``calibrate`` saves each evaluation as it goes (evaluations.jsonl) and a rerun takes them from there; a
    line of another context (other targets or coopsym) or cut short by a kill is ignored."""
    import math

    from coopsym.thesis.calibration import Setup, Targets
    from coopsym.thesis.calibration.journal import Journal

    targets = Targets({"cac": {"total": 1.0}}, durations=(10.0,))
    path = tmp_path / "evaluations.jsonl"
    j = Journal(path, targets)
    a, b = Setup(duration=10.0), Setup(duration=10.0, gamma=2.0)
    efforts = {"arm1": (1.0, 2.0, 3.0), "arm2": (1.0, 2.0, 3.0), "total": 12.0}
    j.add(a, 0.25, efforts, True)
    j.add(b, math.inf, None, False)
    with open(path, "a") as fh:
        fh.write('{"context": "')  # a kill in the middle of a line
    again = Journal(path, targets)
    assert again.resumed == 2 and again.get(a) == (0.25, efforts, True) and again.get(b) == (math.inf, None, False)
    assert again.get(Setup(duration=10.0, K_s=3.0)) is None
    other = Journal(path, Targets({"cac": {"total": 2.0}}, durations=(10.0,)))
    assert other.resumed == 0 and other.get(a) is None


def test_a_terminated_pool_worker_removes_its_half_written_file(tmp_path):
    """A pool's workers are terminated on Ctrl-C: one cut in the middle of writing a run file removes it."""
    import signal

    from coopsym.io import IN_FLIGHT, remove_in_flight

    script = ("import os, signal, time\n"
              "from coopsym.io import atomic_write\n"
              "from coopsym.runs.runner import _worker_init\n"
              "_worker_init(os.getppid())\n"
              "def write(tmp):\n"
              "    open(tmp, 'w').write('half')\n"
              "    print('writing', flush=True)\n"
              "    time.sleep(60)\n"
              f"atomic_write({str(tmp_path / 'run.npz')!r}, write)\n")
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, env=ENV)
    try:
        assert proc.stdout.readline().strip() == "writing"
        assert len(list(tmp_path.iterdir())) == 1  # the temporary file
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 128 + signal.SIGTERM
    finally:
        if proc.poll() is None:
            proc.kill()
    assert list(tmp_path.iterdir()) == []
    assert not IN_FLIGHT and remove_in_flight() is None
