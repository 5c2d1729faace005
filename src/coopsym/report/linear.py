"""The report's linear-analysis section, rendered from :func:`coopsym.linear.study.linear_study`'s data."""
from __future__ import annotations


def _pole(p: dict) -> str:
    s = f"{p['s_real']:.3g}"
    if abs(p["s_imag"]) > 1e-9:
        s += f" {'+' if p['s_imag'] > 0 else '-'} {abs(p['s_imag']):.3g}j"
    return s


def _num(v, fmt: str = ".3g") -> str:
    return "never" if v is None else format(v, fmt)


def linear_markdown(data: dict) -> list[str]:
    """Markdown lines of the section (a heading, how the gains were chosen, the poles, the step check and the
    designed-gain sweep)."""
    c = data["controllers"]
    cac = c["cac"]["gains"]
    L = ["## Linear analysis of the closed loop", "",
         "How the gains were chosen: the thesis gives none of its gains. The ones used throughout this report "
         f"(gamma = {cac['gamma']:g}, K_s = diag{tuple(cac['K_s'])}, K_i = diag{tuple(cac['K_i'])}, Gamma = "
         f"{cac['Gamma'][0]:g}, squeeze {cac['squeeze']:g} N; the AFC and HIC share gamma, K_s and K_i) were set "
         "once, by hand, on the CAC (time constant 1/gamma = 0.5 s, fast against the 6.6 s trajectory) and shared, "
         "so the comparison isolates what models the dynamics. This section measures what they give and what a "
         "design on the linearized error dynamics changes (`coopsym linearize`, `coopsym.linear`).", "",
         f"One sample of the compiled closed loop (plant and controller, dt = 1 ms) is linearized at the end of each "
         f"{data['duration_s']:g} s run at alpha = 0 into a discrete `control.StateSpace` (inputs: a joint-torque "
         "disturbance on every joint; outputs: the payload pose error and each arm's internal-force error). Poles "
         "as s = ln z / dt; the rigid grasp's Baumgarte stabilization adds constraint modes at -50 1/s, and the CAC's "
         "adapted payload mass adds adaptation modes at 0 (the AFC's and HIC's ~10^5 adapted parameters are held).",
         "", "| controller | physical poles [1/s] | dominant: damping, time constant | constraint modes | "
         "adaptation |", "|---|---|---|---|---|"]
    for name, row in c.items():
        dom = row["dominant"]
        L.append(f"| {name.upper()} | {', '.join(_pole(p) for p in row['physical'])} | {dom['damping']:.2f}, "
                 f"{dom['time_constant']:.3g} s | {row['constraint_modes']} | "
                 f"{'held' if row['adaptation_held'] else str(row['adaptation_modes']) + ' modes at 0'} |")
    sc = data["step_check"]
    L += ["", f"Cross-check: a {sc['amplitude_Nm']:g} N m torque step on {sc['joint']} from the state at the end of "
          f"a 30 s CAC run (where the reference is at rest; earlier the loop is time-varying), held "
          f"{sc['duration_s']:g} s, on the nonlinear loop against the linearization's step response: the payload "
          f"pose responses differ by {100 * sc['relative_deviation']:.2f} % of the linear response's peak "
          f"({sc['linear_peak_per_Nm']:.3g} m or rad per N m).", "",
          "Designed gains: `design_gains` scales gamma and K_s by k and K_i by k^2 (the scaling of time) so that the "
          "dominant physical pole of the loop linearized at rest on the final pose sits at the chosen value; each "
          "design then runs on the nonlinear loop for 30 s (settling: position error below 1 mm from then on).", "",
          "| designed pole [1/s] | k (gamma) | dominant at the run's end [1/s] | settling (alpha 0) | final position "
          "/ force error (alpha 0) | max position / force error, last 5 s (alpha 1) | effort beta (alpha 0) |",
          "|---|---|---|---|---|---|---|"]
    g0 = data["design"][0]["gains"]["gamma"]
    for row in data["design"]:
        a0, a1 = row["alpha0"], row["alpha1"]
        label = "as given" if row["designed_pole"] == "given" else f"{row['designed_pole']:g}"
        L.append(f"| {label} | {row['gains']['gamma'] / g0:.3g} ({row['gains']['gamma']:.3g}) | "
                 f"{_pole(row['dominant_at_end'])} | {_num(a0['settling_time_1mm'])} s | "
                 f"{a0['final_position_error']:.2e} m / {a0['final_force_error']:.2e} N | "
                 f"{a1['max_abs_position_error_last_5s']:.2e} m / {a1['max_abs_force_error_last_5s']:.2e} N | "
                 f"{a0['effort_total']:.1f} |")
    L.append("")
    return L
