"""The ``rackfeeder`` command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import rackfeeder as rf


def _cmd_model(args: argparse.Namespace) -> int:
    p = rf.Params.from_toml(args.params) if args.params else rf.Params.lab_rig()
    kappas = [float(k) for k in args.kappa.split(",")]
    print("rackfeeder design model" + (f" ({args.params})" if args.params else " (lab_rig, representative)"))
    header = (
        f"{'kappa':>6} {'f_1 [Hz]':>9} {'zeta [%]':>9} {'k_V0':>6} {'k_V1':>7} "
        f"{'k_V2 [s]':>9} {'k_V3 [s^2]':>11} {'k_V4 [s^3]':>11}"
    )
    print(header)
    print("-" * len(header))
    for kappa in kappas:
        f, zeta = rf.model.first_mode(p, kappa)
        k = rf.model.feedforward_gains(p, kappa)
        print(
            f"{kappa:6.2f} {f:9.3f} {100 * zeta:9.3f} {k[0]:6.1f} {k[1]:7.4f} "
            f"{k[2]:9.5f} {k[3]:11.3e} {k[4]:11.3e}"
        )
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rackfeeder",
        description="Model predictive trajectory control for high-speed rack feeders.",
    )
    parser.add_argument("--version", action="version", version=rf.__version__)
    sub = parser.add_subparsers(dest="command", required=True)
    m = sub.add_parser("model", help="bending mode and feedforward gains at several cage heights")
    m.add_argument("--params", help="parameter TOML file (default: the embedded lab_rig)")
    m.add_argument("--kappa", default="0,0.25,0.5,0.75,1", help="comma-separated kappa values")
    m.set_defaults(func=_cmd_model)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ValueError, RuntimeError, OSError) as e:
        print(f"rackfeeder: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
