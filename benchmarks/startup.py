"""Start-up cost: CPU time of ``import coopsym`` and of ``coopsym --help`` in fresh interpreters, and the modules
that cost most to import (``python -X importtime``).

Prints ONE JSON object on stdout. Run from the repository root:

    .venv/bin/python benchmarks/startup.py

CPU time is the child's user + system time (``resource.getrusage(RUSAGE_CHILDREN)`` around each run), the median
of REPEATS fresh processes; the target is < 0.5 s for both.
"""
from __future__ import annotations

import json
import os
import re
import resource
import statistics
import subprocess
import sys
from pathlib import Path

REPEATS = 7
TARGET_S = 0.5
COOPSYM = str(Path(sys.executable).with_name("coopsym"))


def cpu_of(cmd: list[str]) -> float:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, check=True, capture_output=True, env=dict(os.environ, MPLBACKEND="Agg"))
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def slowest_imports(n: int = 8) -> list[dict]:
    proc = subprocess.run([sys.executable, "-X", "importtime", "-c", "import coopsym"], capture_output=True,
                          text=True, check=True)
    rows = []
    for line in proc.stderr.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \|(\s*)(\S+)", line)
        if m and len(m.group(3)) <= 3:  # top-level and first-level imports only
            rows.append({"module": m.group(4), "cumulative_ms": int(m.group(2)) / 1e3})
    return sorted(rows, key=lambda r: -r["cumulative_ms"])[:n]


def main() -> int:
    runs = {"import_coopsym": [sys.executable, "-c", "import coopsym"], "coopsym_help": [COOPSYM, "--help"],
            "python_alone": [sys.executable, "-c", "pass"]}
    out: dict = {"repeats": REPEATS, "target_cpu_s": TARGET_S}
    for name, cmd in runs.items():
        times = [cpu_of(cmd) for _ in range(REPEATS)]
        out[f"{name}_cpu_s"] = statistics.median(times)
        out[f"{name}_cpu_s_range"] = [min(times), max(times)]
    out["meets_target"] = max(out["import_coopsym_cpu_s"], out["coopsym_help_cpu_s"]) < TARGET_S
    out["slowest_imports"] = slowest_imports()
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
