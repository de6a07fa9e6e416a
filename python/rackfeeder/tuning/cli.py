"""``rackfeeder tune``: choose M, eta and mu (and the observer noise) for a machine
over an uncertainty box."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from rackfeeder._rackfeeder import Limits, Params
from rackfeeder.tuning.search import tune
from rackfeeder.tuning.study import ISSUE_BOX, RIG_PLANT

#: The named machines: their nominal parameters and limits.
MACHINES = {
    "lab_rig": (Params.lab_rig, Limits.paper),
    "industrial_mast": (Params.industrial_mast, Limits.industrial),
}


def parse_box(text: str) -> dict[str, tuple[float, float]]:
    """``"m_K=0.75:2,E=0.9:1.1"`` -> ``{"m_K": (0.75, 2.0), "E": (0.9, 1.1)}``."""
    box: dict[str, tuple[float, float]] = {}
    for item in text.split(","):
        name, sep, rng = item.strip().partition("=")
        lo, sep2, hi = rng.partition(":")
        if not sep or not sep2:
            raise ValueError(f"--box: {item!r} is not NAME=LOW:HIGH")
        try:
            box[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ValueError(f"--box: {item!r}: LOW and HIGH must be numbers") from None
    return box


def parse_numbers(flag: str, text: str) -> list[float]:
    """A comma-separated list of numbers given for ``flag`` (empty items skipped)."""
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{flag}: {text!r} is not a comma-separated list of numbers") from None


def cmd_tune(args: argparse.Namespace) -> int:
    make_params, make_limits = MACHINES[args.machine]
    p = Params.from_toml(args.params) if args.params else make_params()
    box = parse_box(args.box) if args.box else dict(ISSUE_BOX)
    print(
        f"rackfeeder tune: {args.params or args.machine}, box {box}, budget {args.budget} "
        "candidates (training runs on shrunk corners + random points, noise seed 0)"
    )
    try:
        modes = [int(m) for m in args.modes.split(",")]
    except ValueError:
        raise ValueError(f"--modes: {args.modes!r} is not a comma-separated list of ints") from None
    shares, deflections = (
        parse_numbers("--rest-horizons", args.rest_horizons),
        parse_numbers("--rest-deflections", args.rest_deflections),
    )
    res = tune(
        p,
        box,
        rest_horizons=shares,
        rest_deflections=deflections,
        limits=make_limits(),
        budget=args.budget,
        workers=args.workers,
        adaptive=args.adaptive,
        plants=[dataclasses.replace(RIG_PLANT, modes=m) for m in modes],
        observer_noise=args.observer_noise,
    )
    s = res.held_out_summary()
    c = res.controller
    worst: Any = s["worst_score"]
    k = c.kalman
    print(
        f"chosen: M = {c.horizon} (rest {c.rest_horizon}"
        + (f", from |v_1| {1e3 * c.rest_deflection:.3g} mm" if c.rest_deflection else "")
        + f"), eta = {c.eta:.4g}, mu = {c.mu:.3g}; "
        "Kalman q_y_S_ddot "
        f"{k.q_y_S_ddot:.3g}, q_v_1_ddot {k.q_v_1_ddot:.3g}, q_d {k.q_d:.3g}, "
        f"q_higher_modes {k.q_higher_modes:.3g}"
    )
    print(
        f"held-out ({s['n']} runs, other points and seeds): {s['passes']} meet every bound, "
        f"{s['bounded']} bounded, median max|e_y| motion {1e3 * s['median_motion']:.2f} mm; "  # type: ignore[operator]
        f"worst score {worst.verdict.score:.2f} at {worst.factors} ({worst.scenario}, "
        f"seed {worst.seed})"
    )
    res.write_toml(args.out)
    print(f"wrote {args.out} (rackfeeder simulate --config {args.out})")
    return 0


def add_parser(sub: Any) -> None:
    t = sub.add_parser(
        "tune", help="choose M, eta, mu over an uncertainty box (held-out figures) -> TOML"
    )
    t.add_argument("--machine", choices=sorted(MACHINES), default="lab_rig")
    t.add_argument("--params", help="nominal parameter TOML (default: the machine's set)")
    t.add_argument(
        "--box", help="NAME=LOW:HIGH factors, comma-separated (default: the acceptance box)"
    )
    t.add_argument(
        "--adaptive", action="store_true", help="online cage-mass adaptation on in every candidate"
    )
    t.add_argument(
        "--observer-noise",
        action="store_true",
        help="also search the Kalman process noise levels (factors 0.1-10 of the preset's)",
    )
    t.add_argument(
        "--modes",
        default="3",
        help="Ritz functions of the truth plants trained and held out on, e.g. 3,6 (default 3)",
    )
    t.add_argument(
        "--rest-horizons",
        default="",
        help="shares of M also tried as each candidate's rest_horizon, e.g. 0.7 (default none)",
    )
    t.add_argument(
        "--rest-deflections",
        default="",
        help="shares of the Fig. 8 deflection also tried as each rest-horizon candidate's "
        "rest_deflection, e.g. 0.02 (default none)",
    )
    t.add_argument("--budget", type=int, default=16, help="candidates to try (default 16)")
    t.add_argument("--workers", type=int, default=None, help="local processes")
    t.add_argument("--out", default="tuned.toml", help="run file to write")
    t.set_defaults(func=cmd_tune)
