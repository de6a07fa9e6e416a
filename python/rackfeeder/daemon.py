"""A client of the running ``rackfeederd``: transport orders and status over its control socket.

The daemon speaks JSON lines on a Unix-domain socket (``[control] socket``; the protocol is in
docs/daemon.md). With ``[orders] enabled = true`` it takes transport orders while it runs::

    import rackfeeder as rf
    c = rf.daemon.Client("/run/rackfeederd.sock")
    c.move(1.2, 0.8, payload_kg=3.0, wait=True)    # -> the finished order with its figures

Errors from the daemon become exceptions carrying its reason: :class:`OrderRejected` (a
``ValueError``) when a request is rejected for a field, :class:`DaemonError` (a ``RuntimeError``)
otherwise.
"""

from __future__ import annotations

import json
import math
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["Client", "DaemonError", "OrderRejected"]

#: Order states after which an order does not change any more.
FINAL = ("done", "cancelled", "aborted", "failed")


class DaemonError(RuntimeError):
    """The daemon answered with an error; ``reason`` is its message, ``reply`` the whole reply."""

    def __init__(self, reason: str, reply: dict[str, Any] | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.reply = reply or {}


class OrderRejected(DaemonError, ValueError):
    """A request rejected for one field (``field``): nothing in the daemon changed."""

    def __init__(self, reason: str, field: str, reply: dict[str, Any] | None = None) -> None:
        super().__init__(reason, reply)
        self.field = field


class _Conn:
    def __init__(self, path: str, timeout: float | None) -> None:
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.sock.settimeout(timeout)
        self.sock.connect(path)
        self.buf = b""

    def send(self, msg: dict[str, Any]) -> None:
        self.sock.sendall(json.dumps(msg, allow_nan=True).encode() + b"\n")

    def line(self) -> dict[str, Any]:
        while b"\n" not in self.buf:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise DaemonError("the daemon closed the connection")
            self.buf += chunk
        raw, self.buf = self.buf.split(b"\n", 1)
        reply: dict[str, Any] = json.loads(raw)
        return reply

    def close(self) -> None:
        self.sock.close()


def _check(reply: dict[str, Any]) -> dict[str, Any]:
    if reply.get("ok", True) is False:
        reason = str(reply.get("error", "unknown error"))
        if "field" in reply:
            raise OrderRejected(reason, str(reply["field"]), reply)
        raise DaemonError(reason, reply)
    return reply


class Client:
    """A connection to ``rackfeederd``'s control socket at ``socket_path``.

    ``timeout`` [s] bounds each reply (None: wait for ever). Usable as a context manager.
    """

    def __init__(self, socket_path: str | Path, timeout: float | None = 10.0) -> None:
        self.path = str(socket_path)
        self.timeout = timeout
        self._conn = _Conn(self.path, timeout)

    def close(self) -> None:
        """Closes the connection (the daemon keeps running)."""
        self._conn.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def request(self, cmd: str, **fields: Any) -> dict[str, Any]:
        """Sends ``{"cmd": cmd, **fields}`` and returns the reply; raises on an error reply."""
        self._conn.send({"cmd": cmd, **fields})
        return _check(self._conn.line())

    def status(self) -> dict[str, Any]:
        """State, counters, latencies and (orders mode) ``orders``: current id, queued, eta_s."""
        return self.request("status")

    def move(
        self,
        y: float,
        x: float,
        payload_kg: float | None = None,
        wait: bool = False,
        *,
        id: str | None = None,
        limits: dict[str, float] | None = None,
        dwell: float | None = None,
        timeout: float | None = None,
    ) -> dict[str, Any]:
        """Orders a move of the cage to ``y`` = y_K, ``x`` = x_K [m] carrying ``payload_kg``.

        Returns the acceptance (``id``, ``move_s``, ``duration_s``, ``start_in_s`` ...), or with
        ``wait`` the finished order (see :meth:`wait`). Raises :class:`OrderRejected` naming the
        field the daemon rejected (target outside the rack or the beam, non-finite, payload out of
        range, queue full, unknown key ...).
        """
        for name, v in (("to[0]", y), ("to[1]", x), ("payload_kg", payload_kg), ("dwell", dwell)):
            if v is not None and not math.isfinite(v):
                raise OrderRejected(f"{name}: {v} is not a finite number", name)
        msg: dict[str, Any] = {"to": [float(y), float(x)]}
        if payload_kg is not None:
            msg["payload_kg"] = float(payload_kg)
        if id is not None:
            msg["id"] = id
        if limits is not None:
            msg["limits"] = limits
        if dwell is not None:
            msg["dwell"] = float(dwell)
        accepted = self.request("move", **msg)
        if wait:
            return self.wait(accepted["id"], timeout)
        return accepted

    def order(self, order_id: str) -> dict[str, Any]:
        """One order (queued, running or finished) with its status and, when done, ``result``."""
        return self.request("order", id=order_id)

    def orders(self) -> dict[str, Any]:
        """The running and queued orders (``orders``), the last finished ones, and ``eta_s``."""
        return self.request("orders")

    def wait(self, order_id: str, timeout: float | None = None) -> dict[str, Any]:
        """Waits until the order is done and returns it (``result``: max |e_y|, settling time ...).

        Raises :class:`DaemonError` if it was cancelled, aborted or failed instead, and
        ``TimeoutError`` if it is not finished within ``timeout`` seconds.
        """
        end = None if timeout is None else time.monotonic() + timeout
        while True:
            o = self.order(order_id)
            if o["status"] == "done":
                return o
            if o["status"] in FINAL:
                raise DaemonError(f"order {order_id!r} was {o['status']}", o)
            if end is not None and time.monotonic() > end:
                raise TimeoutError(f"order {order_id!r} not done within {timeout} s")
            time.sleep(0.02)

    def cancel(self, order_id: str) -> dict[str, Any]:
        """Removes a queued order (a running move finishes; :meth:`stop` stops it)."""
        return self.request("cancel", id=order_id)

    def stop(self) -> dict[str, Any]:
        """The controlled stop (of a running move; from idle: done)."""
        return self.request("stop")

    def reset(self) -> dict[str, Any]:
        """faulted/done -> idle."""
        return self.request("reset")

    def events(self, timeout: float | None = None) -> Iterator[dict[str, Any]]:
        """The daemon's events from now on, on a connection of their own: ``order_started``,
        ``order_done`` (with ``result``), ``order_cancelled``, ``order_aborted``, ``state``,
        ``fault``. Subscribes at once (events after this call are not missed); ``timeout`` [s]
        bounds the wait for each event (``TimeoutError``)."""
        conn = _Conn(self.path, timeout)
        try:
            conn.send({"cmd": "subscribe"})
            _check(conn.line())
        except BaseException:
            conn.close()
            raise
        return _stream(conn)


def _stream(conn: _Conn) -> Iterator[dict[str, Any]]:
    try:
        while True:
            yield conn.line()  # a timeout raises TimeoutError
    finally:
        conn.close()
