"""What is the thesis's, apart from the toolkit: its controllers' registration (:mod:`.controllers`: FL, CAC, AFC
and HIC, registered through :func:`coopsym.control.registry.register_controller` like any user's), its gains
(:mod:`.gains`: the open choices THESIS.md §6 leaves, made here), the grasp compliance of Table 3.1 and the
disturbance vectors (3.16)-(3.17) of its system (:mod:`.scenario`), the Lyapunov specifications of its theorems
(:mod:`.lyapunov`), and the reproduction of its results: the experiments as data (:mod:`.experiments`), the one
criterion its claims are judged by (:mod:`.verdicts`), the claims table (:mod:`.claims`), the comparisons and
figures the thesis makes (:mod:`.comparisons`, :mod:`.figures`), REPORT.md (:mod:`.report`), the audit of its
printed model (:mod:`.audit`) and the calibration of its open choices to its published efforts
(:mod:`.calibration`). The thesis's system itself, a canonical model like any system file, is
:mod:`coopsym.models.thesis`.

Nothing generic imports this package except the controller registry, which loads :mod:`.controllers` on first
use, and the commands that are the thesis's by nature (``coopsym audit thesis``, ``reproduce``, ``calibrate``,
``sweep``); importing it is cheap (no submodule is imported here).
"""
