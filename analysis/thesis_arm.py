"""Derive the thesis's arm, show what the derivation found, and draw the initial configuration.

    .venv/bin/python analysis/thesis_arm.py [--out reports/]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import coopsym
from coopsym.codegen import compile_function, generate_source
from coopsym.thesis.audit import initial_configuration
from coopsym.models.thesis import thesis_arm
from coopsym.report.figures import thesis_configuration_figure


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="reports", help="output folder (default reports/)")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    model = coopsym.derive_arm(thesis_arm(1))
    bp = coopsym.base_parameters(model)
    print(f"{model.name}: {model.dof} DOF; {len(model.params)} named parameters; base parameters (rank {bp.rank}):")
    for line in bp.regrouping():
        print(f"  {line}")
    print(f"no effect on the dynamics: {', '.join(bp.no_effect) or 'none'}")
    fn = model.function("inverse_dynamics")
    compiled = compile_function(fn)
    print(f"inverse dynamics: {fn.n_instructions()} SX instructions, compiled to {compiled.library}")
    (out / "thesis_arm1_inverse_dynamics.c").write_text(generate_source(fn))
    fig = thesis_configuration_figure(initial_configuration())
    fig.savefig(out / "thesis_configuration.png", dpi=120)
    print(f"wrote {out / 'thesis_configuration.png'} and {out / 'thesis_arm1_inverse_dynamics.c'}")


if __name__ == "__main__":
    main()
