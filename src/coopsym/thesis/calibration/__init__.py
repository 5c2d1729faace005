"""The thesis's unpublished choices recovered from its published numbers (issue 16).

The thesis gives its control efforts per joint (Tables 6.1, 7.1) but not its gains, the frame of the desired
internal force f_d, the squeeze's sign or the run length. :func:`calibrate` searches those choices to match the
published efforts: the discrete ones enumerated, the continuous gains optimized (few evaluations: each distinct
gain set compiles its own loop), the crisp claim "the CAC converges at alpha = 0" as a constraint. It reports
the best fit, the residual per number, the fit of every discrete alternative and a local sensitivity per gain.

    targets = load_targets()                     # the thesis's 27 numbers (thesis_efforts.toml)
    cal = calibrate(targets)                     # the search (CAC runs), then AFC and HIC at the best fit
    write_calibration(cal, "reports/")           # CALIBRATION.md and calibration.json
"""
from .search import (Calibration, Setup, Targets, calibrate, efforts_of, load_targets, setup_config,
                     targets_from_setup, THESIS_TARGETS)
from .render import calibration_markdown, write_calibration

__all__ = ["Calibration", "Setup", "Targets", "THESIS_TARGETS", "calibrate", "calibration_markdown", "efforts_of",
           "load_targets", "setup_config", "targets_from_setup", "write_calibration"]
