"""``rackfeeder identify``: the command line of :func:`rackfeeder.identify.fit`."""

from __future__ import annotations

import argparse
from typing import Any

from rackfeeder._rackfeeder import Params
from rackfeeder.identify.pipeline import DEFAULT_FREE, fit


def add_cli_parser(sub: Any) -> None:
    """Register ``rackfeeder identify`` on an argparse subparsers object."""
    s = sub.add_parser(
        "identify", help="identify parameters from an experiment log (docs/identification.md)"
    )
    s.add_argument(
        "log", help="log CSV (columns t, v_S, v_K, y_S, x_K, v_1_gauge[, t_meas, segment])"
    )
    s.add_argument("--out", required=True, help="write the identified parameters to this TOML")
    s.add_argument("--nominal", help="nominal parameter TOML (default: the embedded lab_rig)")
    s.add_argument("--free", default=",".join(DEFAULT_FREE), help="comma-separated free parameters")
    s.add_argument(
        "--delay", type=int, help="measurement delay [samples] (default: t_meas or estimated)"
    )
    s.add_argument("--modes", type=int, default=3, help="Ritz functions of the structural model")
    s.add_argument("--plots", help="folder for the identification plots")
    s.set_defaults(func=cmd_identify)


def cmd_identify(args: argparse.Namespace) -> int:
    """``rackfeeder identify LOG --out params.toml``: print the table, write the TOML."""
    nominal = Params.from_toml(args.nominal) if args.nominal else Params.lab_rig()
    free = [k.strip() for k in args.free.split(",") if k.strip()]
    result = fit(args.log, nominal=nominal, free=free, delay=args.delay, modes=args.modes)
    print(result.report(plots=args.plots))
    result.params.to_toml(args.out)
    print(f"\nwrote {args.out}")
    return 0
