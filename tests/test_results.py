"""SimResult as users handle it: component names and units, pandas and python-control views, a short repr,
compressed files that load back, and figures labelled right for planar and spatial systems."""
from pathlib import Path

import control
import numpy as np
import pytest

from coopsym.runs import make_config, simulate, with_scenario
from coopsym.sim.results import SimResult

DATA = Path(__file__).resolve().parents[1] / "src" / "coopsym" / "models" / "data"


@pytest.fixture(scope="module")
def run():
    return simulate(make_config("cac", duration=1.0, alpha=1.0))


def legend_texts(ax) -> list[str]:
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg else []


def test_components_and_units(run):
    assert run.component_names("x_err") == ("x", "y", "psi")
    assert run.component_units("x_err") == ("m", "m", "rad")
    assert run.component_names("f_err2") == ("fx", "fy", "m_psi")
    assert run.component_units("f_err2") == ("N", "N", "N m")
    assert run.component_names("tau1") == ("q1", "q2", "q3") and run.component_names("s1") == ("q1", "q2", "q3")
    assert run.component_names("grasp_mismatch")[3] == "arm2_x" and run.component_units("grasp_mismatch")[5] == "rad"
    names = [c for c, _, _ in run.columns()]
    assert "f_err1.m_psi" in names and "energy_T" in names and len(names) == len(set(names))


def test_pandas_and_python_control_views(run):
    pd = pytest.importorskip("pandas")
    df = run.to_pandas(["x_err", "f_err1"])
    assert isinstance(df, pd.DataFrame) and df.shape == (run.steps, 6)
    assert np.array_equal(df["x_err.psi"].to_numpy(), run["x_err"][:, 2])
    assert df.attrs["units"]["f_err1.m_psi"] == "N m" and np.array_equal(df.index.to_numpy(), run.time)
    tr = run.to_timeresponse(("x_err", "f_err1"))
    assert isinstance(tr, control.TimeResponseData)
    assert tr.output_labels[:3] == ["x_err_x", "x_err_y", "x_err_psi"]
    assert np.array_equal(tr.outputs[5], run["f_err1"][:, 2]) and np.array_equal(tr.time, run.time)


def test_repr_is_short_and_says_what_the_run_is(run):
    text = repr(run)
    assert len(text) < 200 and text.startswith("SimResult(cac, 1000 samples") and "finished" in text


def test_saved_compressed_and_loaded_back(run, tmp_path):
    npz, side = run.save(tmp_path / "run.npz")
    plain, _ = run.save(tmp_path / "plain.npz", compress=False)
    assert npz.stat().st_size < 0.9 * plain.stat().st_size
    back = SimResult.load(npz)
    assert back.components == run.components and back.units == run.units
    for name, arr in run.signals.items():
        assert np.array_equal(back[name], arr), name


def test_planar_figure_labels(run):
    fig = run.plot()
    axes = fig.axes
    assert legend_texts(axes[0]) == ["x [m]", "y [m]"] and legend_texts(axes[1]) == ["psi [rad]"]
    assert axes[0].get_ylabel() == "payload position error [m]" and axes[4].get_yscale() == "log"
    assert "arm 2: m_psi [N m]" in legend_texts(axes[3])


def spatial_result(n: int = 50) -> SimResult:
    rng = np.random.default_rng(0)
    pose, wrench = ("x", "y", "z", "roll", "pitch", "yaw"), ("fx", "fy", "fz", "m_roll", "m_pitch", "m_yaw")
    joints = tuple(f"q{k}" for k in range(1, 7))
    signals = {"x_err": rng.normal(size=(n, 6)), "f_err1": rng.normal(size=(n, 6)), "f_err2": rng.normal(size=(n, 6)),
               "tau1": rng.normal(size=(n, 6)), "tau2": rng.normal(size=(n, 6))}
    units = {"x_err": "m, m, m, rad, rad, rad", "f_err1": "N, N, N, N m, N m, N m", "f_err2": "N, N, N, N m, N m, N m",
             "tau1": "N m", "tau2": "N m"}
    comps = {"x_err": pose, "f_err1": wrench, "f_err2": wrench, "tau1": joints, "tau2": joints}
    return SimResult(np.arange(n) * 1e-3, signals, units, {"config": {"controller": "cac"}}, {}, None, comps)


def test_spatial_figure_puts_z_with_the_positions_and_the_angles_apart():
    fig = spatial_result().plot()
    pos, rot, force, moment = (legend_texts(ax) for ax in fig.axes[:4])
    assert pos == ["x [m]", "y [m]", "z [m]"] and rot == ["roll [rad]", "pitch [rad]", "yaw [rad]"]
    assert "arm 1: fz [N]" in force and "arm 2: m_yaw [N m]" in moment and not any("[m]" in t for t in rot)


@pytest.mark.slow
def test_two_ur5_run_plots_as_spatial(tmp_path):
    res = simulate(with_scenario(make_config("cac", model=str(DATA / "two_ur5.toml"), duration=0.5)))
    fig = res.plot()
    assert legend_texts(fig.axes[0]) == ["x [m]", "y [m]", "z [m]"]
    assert legend_texts(fig.axes[1]) == ["roll [rad]", "pitch [rad]", "yaw [rad]"]
    pytest.importorskip("pandas")
    assert res.to_pandas(["x_err"]).shape == (res.steps, 6)
