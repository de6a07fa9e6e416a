import os
from collections.abc import Callable
from pathlib import Path

import pytest

import rackfeeder as rf

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture
def p() -> rf.Params:
    return rf.Params.lab_rig()


@pytest.fixture
def direct_run() -> Callable[[rf.Trajectory, rf.sweep.Case], rf.SimResult]:
    """``rf.simulate`` of a sweep case on ``traj``, called directly (not through
    the sweep's runner): the reference the sweep's and the peers' rows are checked on."""

    def run(traj: rf.Trajectory, case: rf.sweep.Case) -> rf.SimResult:
        return rf.simulate(
            traj,
            params=case.design_params(),
            plant_params=case.resolved_plant_params(),
            controller=case.controller,
            plant=case.plant,
            seed=case.seed,
        )

    return run


def _daemon_binary() -> Path | None:
    if os.environ.get("RACKFEEDERD"):
        return Path(os.environ["RACKFEEDERD"])
    roots = [Path(os.environ["CARGO_TARGET_DIR"])] if os.environ.get("CARGO_TARGET_DIR") else []
    roots.append(REPO / "target")
    found = [
        r / prof / "rackfeederd"
        for r in roots
        for prof in ("release", "debug")
        if (r / prof / "rackfeederd").is_file()
    ]
    return max(found, key=lambda p: p.stat().st_mtime) if found else None


@pytest.fixture(scope="session")
def daemon() -> Path:
    """The built rackfeederd (under $CARGO_TARGET_DIR or ./target, release or debug, the
    newest; or $RACKFEEDERD); the test is skipped if there is none."""
    b = _daemon_binary()
    if b is None:
        pytest.skip(
            "no rackfeederd binary under $CARGO_TARGET_DIR or ./target (release/debug); "
            "build it with `cargo build -p rackfeederd --release` to run these tests"
        )
    return b
