"""The calibration's evaluations, saved as they are made (``evaluations.jsonl`` in the output folder: one JSON line
per cost evaluation, appended and flushed at once), so that an interrupted ``coopsym calibrate`` resumes from
them: a setup already scored for the same targets and the same coopsym is not run again.

Each line holds the setup (every field), the cost, the convergence flag, the efforts, and the ``context`` it was
scored in (a hash of the targets and coopsym's version); lines of another context, and a last line cut short by
a kill, are ignored."""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

from ... import __version__
from ...io import append_line, read_user_file

JOURNAL = "evaluations.jsonl"
MAX_BYTES = 64 * 2**20


def _key(setup) -> str:
    return json.dumps(dataclasses.asdict(setup), sort_keys=True)


class Journal:
    """Scores by setup, read from ``path`` and appended to it."""

    def __init__(self, path: str | Path, targets):
        self.path = Path(path)
        digest = json.dumps({"targets": dataclasses.asdict(targets), "coopsym": __version__}, sort_keys=True,
                            default=str)
        self.context = hashlib.sha256(digest.encode()).hexdigest()[:16]
        self.scores: dict[str, tuple] = {}
        self.resumed = 0
        if self.path.exists():
            text = read_user_file(self.path, "the calibration's evaluations", max_bytes=MAX_BYTES).decode(
                "utf-8", "replace")
            for line in text.splitlines():
                try:
                    entry = json.loads(line)
                    if entry.get("context") != self.context:
                        continue
                    cost = math.inf if entry["cost"] is None else float(entry["cost"])
                    self.scores[json.dumps(entry["setup"], sort_keys=True)] = (cost, entry["efforts"],
                                                                               bool(entry["converged"]))
                except (ValueError, KeyError, TypeError, AttributeError):
                    continue  # a line cut short by a kill, or not ours
            self.resumed = len(self.scores)

    def get(self, setup):
        """(cost, efforts, converged) saved for ``setup``, or None."""
        hit = self.scores.get(_key(setup))
        if hit is None:
            return None
        cost, efforts, conv = hit
        return cost, _tuples(efforts), conv

    def add(self, setup, cost: float, efforts, converged: bool) -> None:
        self.scores[_key(setup)] = (cost, efforts, converged)
        append_line(self.path, json.dumps({"context": self.context, "setup": dataclasses.asdict(setup),
                                           "cost": cost if math.isfinite(cost) else None, "converged": converged,
                                           "efforts": efforts}, default=float))


def _tuples(efforts):
    """JSON gives lists where the search made tuples (per-joint efforts)."""
    if not isinstance(efforts, dict):
        return efforts
    return {k: tuple(v) if isinstance(v, list) else v for k, v in efforts.items()}
