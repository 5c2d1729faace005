"""``coopsym audit thesis``: the thesis's printed model (Sec. 3.5) against the derivation
(:mod:`coopsym.thesis.audit`); thesis-specific by nature."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..io import check_directory
from .common import BUILTIN_MODELS, save_figure
from .options import common_options


def add_parser(sub) -> None:
    p = sub.add_parser("audit", help="compare what the thesis printed with the model derived from physics",
                       description="Audit the thesis's printed model (Sec. 3.5) against the derivation. Each "
                                   "finding is a check with a stable id; exit status 0 when the audit ran.")
    p.add_argument("target", choices=BUILTIN_MODELS, help="what to audit")
    p.add_argument("--out", metavar="DIR", help="also write DIR/AUDIT.md and DIR/audit.json")
    common_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..io import atomic_write_text
    from ..progress import Stage
    from ..report.figures import thesis_configuration_figure
    from ..report.markdown import audit_markdown
    from ..thesis.audit import audit_thesis

    if args.out:
        check_directory(args.out)
    # Told as it goes when it writes files (make demo): with a cold compile cache the audit takes ~15 s.
    with Stage("audit", 1, enabled=bool(args.out), expected_s=15.0) as stage:
        stage.start("the printed model of Sec. 3.5 against the derivation")
        report = audit_thesis(samples=args.samples, seed=args.seed)
        stage.advance("the audit")
    if args.out:
        out = Path(args.out)
        atomic_write_text(out / "audit.json", report.to_json(indent=2) + "\n")
        atomic_write_text(out / "AUDIT.md", audit_markdown(report))
        save_figure(thesis_configuration_figure(report.meta["initial_configuration"]),
                    out / "thesis_configuration.png")
        print(f"wrote {out / 'AUDIT.md'}, {out / 'audit.json'} and {out / 'thesis_configuration.png'}",
              file=sys.stderr)
    print(report.to_json(indent=2) if args.json else report.table())
    return 0
