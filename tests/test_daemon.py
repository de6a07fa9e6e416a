"""rf.daemon.Client and ``rackfeeder order`` against a ``rackfeederd`` they start and stop.

The daemon runs the sim backend in real time with ``[orders] enabled`` on a Unix socket in a
temporary directory. Skipped without a built binary (see tests/conftest.py).
"""

from __future__ import annotations

import json
import math
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

import rackfeeder as rf
from rackfeeder.cli import main
from rackfeeder.daemon import Client, DaemonError, OrderRejected

CONFIG = """
[trajectory]
source = "waypoints"
waypoints = [[0.5, 0.6]]
dwell = 0.1
[control]
socket = "{socket}"
[telemetry]
path = "telemetry.csv"
[safety]
max_deadline_misses = 1000
[orders]
enabled = true
capacity = 4
"""


@pytest.fixture
def running(daemon: Path, tmp_path: Path) -> Iterator[Path]:
    sock = tmp_path / "rf.sock"
    cfg = tmp_path / "daemon.toml"
    cfg.write_text(CONFIG.format(socket=sock))
    proc = subprocess.Popen(
        [str(daemon), "--config", str(cfg), "--no-rt", "--duration", "120"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        t0 = time.monotonic()
        while not sock.exists():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() - t0 < 10, "no control socket"
            time.sleep(0.01)
        yield sock
    finally:
        if proc.poll() is None:
            try:
                with Client(sock) as c:
                    c.stop()
                proc.wait(timeout=10)
            except (OSError, DaemonError, subprocess.TimeoutExpired):
                proc.kill()
                proc.wait()


def test_a_move_is_driven_to_its_target_and_reported(running: Path) -> None:
    with rf.daemon.Client(running) as c:
        assert c.status()["state"] == "idle"
        events = c.events(timeout=20)
        accepted = c.move(0.9, 0.8, payload_kg=2.0)
        assert accepted["to"] == [0.9, 0.8] and accepted["payload_kg"] == 2.0
        assert 0.2 < accepted["move_s"] < accepted["duration_s"]
        done = c.wait(accepted["id"], timeout=20)
        assert done["status"] == "done"
        res = done["result"]
        # The accuracy against the closed-loop simulation is tested in Rust
        # (crates/rackfeederd/tests/orders.rs); here: plausible and at the target.
        assert 0 < res["max_abs_e_y"] < 1e-2
        assert res["abs_e_y_settled"] <= 0.05e-3 and res["abs_e_x_settled"] <= 0.5e-3
        assert res["settling_time"] is not None and res["settling_time"] < 0.5
        seen = []
        for e in events:
            seen.append(e)
            if e["event"] == "order_done":
                break
        names = [e["event"] for e in seen]
        assert names.index("order_started") < names.index("order_done")
        assert seen[-1]["id"] == accepted["id"] and seen[-1]["result"] == res
        # The open event stream is the one subscriber.
        assert c.status()["orders"] == {
            "current": None, "queued": 0, "eta_s": 0.0, "events_dropped": 0, "subscribers": 1
        }  # fmt: skip


def test_rejections_carry_the_daemons_reason_and_change_nothing(running: Path) -> None:
    with Client(running) as c:
        first = c.move(1.8, 1.2, id="long")
        c.move(1.0, 0.8, id="second")
        # Accepted is not yet started: the book learns of the start from the cycle.
        deadline = time.monotonic() + 10.0
        while c.order("long")["status"] != "running" and time.monotonic() < deadline:
            time.sleep(0.005)
        assert c.order("long")["status"] == "running"
        before = c.orders()["orders"]
        for kwargs, field in [
            ({"y": 1.0, "x": 9.0}, "to[1]"),
            ({"y": 1.0, "x": 0.5, "payload_kg": -1.0}, "payload_kg"),
            ({"y": 1.0, "x": 0.5, "id": "second"}, "id"),
            ({"y": 1.0, "x": 0.5, "limits": {"jerk": 1.0}}, "limits.jerk"),
        ]:
            with pytest.raises(OrderRejected) as err:
                c.move(**kwargs)  # type: ignore[arg-type]
            assert err.value.field == field and err.value.reason.startswith(field)
            assert isinstance(err.value, ValueError)
        with pytest.raises(OrderRejected, match="finite"):
            c.move(math.nan, 0.5)
        # The daemon itself names a NaN's field too (Python's json writes NaN).
        with pytest.raises(OrderRejected) as err:
            c.request("move", to=[math.nan, 0.5])
        assert err.value.field == "to[0]"
        after = c.orders()["orders"]
        assert [(o["id"], o["seq"], o["to"]) for o in after] == [
            (o["id"], o["seq"], o["to"]) for o in before
        ]
        with pytest.raises(DaemonError, match="running"):
            c.cancel(first["id"])
        assert c.cancel("second")["cancelled"] is True
        assert c.order("second")["status"] == "cancelled"
        assert c.wait("long", timeout=20)["status"] == "done"
        with pytest.raises(DaemonError, match="cancelled"):
            c.wait("second", timeout=1)


def test_cli_order_waits_and_prints_the_finished_order(
    running: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["order", "--socket", str(running), "--to", "0.7", "0.5", "--payload", "1.5"]
    assert main([*argv, "--wait", "--timeout", "20"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "done" and out["to"] == [0.7, 0.5] and out["payload_kg"] == 1.5
    assert main(["order", "--socket", str(running), "--to", "0.7", "5.0"]) == 2
    assert "to[1]" in capsys.readouterr().err
