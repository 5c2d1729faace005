"""The targets file's reader and schema, before :func:`coopsym.thesis.calibration.search.load_targets` interprets it:
read through the shared guarded reader (a regular UTF-8 file of bounded size: FIFOs, devices, binary, UTF-16 and
deep nesting refused), then every key and type checked, all problems at once, each with its path and, for an
unknown key, the close match (``[serach]`` -> did you mean 'search'?). Numbers must be finite (``inf > 0`` passes
a bare comparison)."""
from __future__ import annotations

import difflib
import math
from pathlib import Path

from ...errors import ModelError
from ...models.files import read_toml

TARGET_KEYS = {"arm1": 3, "arm2": 3, "arm1_total": 0, "arm2_total": 0, "total": 0}
"""A controller table's keys: per-joint efforts (3 numbers) or totals (a number)."""
SEARCH_KEYS = {"fd_frames": "strings", "elbows": "strings", "grasps": "strings", "gains": "strings",
               "plants": "strings", "squeeze_signs": "integers", "durations": "positives", "fit": "string",
               "gain_range": "number", "starts": "integer"}
"""``[search]``'s keys and their types (which values are allowed is load_targets's check)."""
TABLES = ("cac", "afc", "hic", "search")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _unknown(key: str, valid, where: str) -> str:
    close = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"{where}unknown key {key!r}{hint}; valid keys are {', '.join(sorted(valid))}"


def _type_problem(kind: str, v) -> str | None:
    if kind == "string":
        return None if isinstance(v, str) else "a string"
    if kind == "number":
        return None if _number(v) else "a finite number"
    if kind == "integer":
        return None if isinstance(v, int) and not isinstance(v, bool) and v >= 1 else "an integer >= 1"
    if not isinstance(v, list):
        return {"strings": "an array of strings", "integers": "an array of integers",
                "positives": "an array of finite numbers > 0"}[kind]
    if kind == "strings" and not all(isinstance(x, str) for x in v):
        return "an array of strings"
    if kind == "integers" and not all(isinstance(x, int) and not isinstance(x, bool) for x in v):
        return "an array of integers"
    if kind == "positives" and not (v and all(_number(x) and x > 0 for x in v)):
        return "a non-empty array of finite numbers > 0"
    return None


def check_targets(data: dict) -> tuple[dict, list[str]]:
    """(the contents without what cannot be interpreted, the problems found): unknown keys (with close matches),
    tables that are not tables, ``[search]`` values of the wrong type, non-finite numbers. The values' ranges and
    choices are :func:`~coopsym.thesis.calibration.search.load_targets`'s to check, on what is returned."""
    problems, clean = [], {}
    for key, table in data.items():
        if key not in TABLES:
            problems.append(_unknown(key, TABLES, ""))
            continue
        if not isinstance(table, dict):
            problems.append(f"[{key}]: expected a table, got {table!r:.60}")
            continue
        kept = clean.setdefault(key, {})
        known = SEARCH_KEYS if key == "search" else TARGET_KEYS
        for k, v in table.items():
            if k not in known:
                problems.append(_unknown(k, known, f"[{key}]: "))
            elif key == "search" and (want := _type_problem(SEARCH_KEYS[k], v)) is not None:
                problems.append(f"[search].{k}: expected {want}, got {v!r:.60}")
            else:
                kept[k] = v
                numbers = v if isinstance(v, list) else [v]
                if any(isinstance(x, float) and not math.isfinite(x) for x in numbers):
                    problems.append(f"[{key}].{k}: expected finite numbers, got {v!r:.60}")
    return clean, problems


def read_targets(path: str | Path) -> tuple[dict, list[str]]:
    """The targets file's contents, read through the guarded reader (ModelError when it cannot be: missing, not
    a regular file, binary, UTF-16, deeply nested, not TOML), and checked: (contents, problems) as
    :func:`check_targets`."""
    return check_targets(read_toml(path, "targets file"))
