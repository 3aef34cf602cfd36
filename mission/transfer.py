"""Thin pymavlink shell: run a :mod:`mission.protocol` transfer over a MAVLink connection.

Everything protocol-related is in the state machine; this module only moves messages
between it and a pymavlink connection, filters what it receives (mission messages from
the vehicle's sysid and compid 1, addressed to us or broadcast), keeps a GCS heartbeat
going, and bounds every loop in iterations and in wall time.

API::

    conn = open_gcs("udpin:0.0.0.0:14550")                 # sysid 255, compid 190
    seen = wait_vehicles(conn, {1, 2}, timeout_s=10)      # sysids heard (HEARTBEAT)
    res = run(conn, Upload(items, config), sysid=1)       # -> TransferResult
    items = upload_verified(conn, 1, items, config)       # upload + download back, or TransferError
    items = download(conn, 1, config)
    schedule = download_schedule(conn, 1, mission.origin, config)   # for a companion
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any, Callable, Iterable

from mission import wire
from mission.messages import MissionItemInt, items_wire_equal
from mission.protocol import Download, Outcome, ProtocolConfig, Transfer, TransferResult, Upload

GCS_SYSID = 255
GCS_COMPID = 190            # MAV_COMP_ID_MISSIONPLANNER: PX4 accepts mission traffic addressed to it
VEHICLE_COMPID = 1          # MAV_COMP_ID_AUTOPILOT1
MAV_AUTOPILOT_INVALID = 8
MAV_TYPE_GCS = 6
HEARTBEAT_PERIOD_S = 1.0    # MAVLink heartbeat rate
RECV_SLICE_S = 0.02         # longest blocking receive between polls of the state machine

log = logging.getLogger("mission.transfer")


class TransferError(Exception):
    """A mission transfer with a vehicle failed; the message names the vehicle and the item."""

    def __init__(self, sysid: int, message: str, result: TransferResult | None = None) -> None:
        super().__init__(f"vehicle {sysid}: {message}")
        self.sysid = sysid
        self.result = result


class LinkError(Exception):
    """The connection could not be opened or a vehicle was not heard."""


class ConnectionStringError(ValueError):
    """The connection string itself is malformed (unknown scheme, bad port, no such form)."""


def check_connection_string(url: str) -> None:
    """Raise ConnectionStringError, saying what a valid string looks like, unless ``url`` parses."""
    from companion.link.connection import LinkError as _CompanionLinkError
    from companion.link.connection import parse_connection
    try:
        parse_connection(url)
    except _CompanionLinkError as exc:
        raise ConnectionStringError(str(exc)) from None


def open_gcs(url: str, sysid: int = GCS_SYSID, compid: int = GCS_COMPID, signing_key: Any = None) -> Any:
    """Open a pymavlink connection as a GCS (MAVLink 2 signed with ``signing_key``, a
    companion.link.signing.SigningKey: every frame not correctly signed is refused and counted).

    A malformed ``url`` raises ConnectionStringError (with a hint); a well-formed one that
    cannot be opened (no such serial device, address not available) raises LinkError.
    """
    from companion.link.connection import LinkError as _CompanionLinkError
    from companion.link.connection import open_connection, parse_connection
    check_connection_string(url)
    try:
        conn = open_connection(parse_connection(url), source_system=sysid, source_component=compid)
    except _CompanionLinkError as exc:
        raise LinkError(str(exc)) from None
    except OSError as exc:
        raise LinkError(f"cannot open {url}: {exc}") from None
    if signing_key is not None:
        from companion.link.signing import sign_mavfile
        conn.signing_guard = sign_mavfile(conn, signing_key)
    return conn


def _heartbeat(conn: Any) -> None:
    conn.mav.heartbeat_send(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, 0)


def wait_vehicles(conn: Any, sysids: Iterable[int], timeout_s: float,
                  clock: Callable[[], float] = time.monotonic) -> set[int]:
    """Wait until a PX4-like HEARTBEAT (compid 1, autopilot valid) arrived from each sysid; return those heard."""
    want, seen = set(sysids), set()
    end = clock() + timeout_s
    next_hb = clock()
    for _ in range(int(timeout_s / RECV_SLICE_S) + 100):
        now = clock()
        if seen >= want or now >= end:
            break
        if now >= next_hb:
            _heartbeat(conn)
            next_hb = now + HEARTBEAT_PERIOD_S
        m = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=min(RECV_SLICE_S * 5, max(0.0, end - now)))
        if m is not None and m.get_srcComponent() == VEHICLE_COMPID and m.autopilot != MAV_AUTOPILOT_INVALID:
            seen.add(m.get_srcSystem())
    return seen & want if want else seen


def wall_budget_s(transfer: Transfer, n_items: int) -> float:
    """An upper bound on a transfer's wall time: every step may use all its retries."""
    cfg = transfer.config
    per_step = cfg.retry_timeout_s * (cfg.max_retries + 1)
    return per_step * (n_items + 3) + 5.0


def run(conn: Any, transfer: Transfer, sysid: int, *, n_items_hint: int = 0,
        clock: Callable[[], float] = time.monotonic,
        on_event: Callable[[Any], None] | None = None) -> TransferResult:
    """Drive ``transfer`` with vehicle ``sysid`` until it finishes; bounded in time and iterations."""
    own_sys, own_comp = conn.mav.srcSystem, conn.mav.srcComponent

    def send(out: Any) -> None:
        for msg in out.send:
            log.debug("%.3f to %d: %s", clock(), sysid, msg)
            conn.mav.send(wire.encode(msg, conn.mav, sysid, VEHICLE_COMPID))
        if on_event is not None:
            for ev in out.events:
                on_event(ev)

    start = clock()
    budget = wall_budget_s(transfer, n_items_hint)
    send(transfer.start(start))
    next_hb = start
    max_loops = int(budget / RECV_SLICE_S) * 4 + 1000     # receives return early when traffic flows
    for _ in range(max_loops):
        if transfer.done:
            break
        now = clock()
        if now - start > budget:
            send(transfer.cancel(now))
            break
        if now >= next_hb:
            _heartbeat(conn)
            next_hb = now + HEARTBEAT_PERIOD_S
        wait = max(0.0, min(RECV_SLICE_S, transfer.deadline_s - now)) if math.isfinite(transfer.deadline_s) \
            else RECV_SLICE_S
        m = conn.recv_match(type=list(wire.MISSION_MESSAGE_TYPES), blocking=True, timeout=wait)
        now = clock()
        if m is not None and m.get_srcSystem() == sysid and m.get_srcComponent() == VEHICLE_COMPID \
                and wire.addressed_to(m, own_sys, own_comp):
            msg = wire.decode(m)
            log.debug("%.3f from %d: %s", now, sysid, msg)
            if msg is not None:
                send(transfer.receive(msg, now))
        send(transfer.poll(now))
    result = transfer.result
    if result is None:                       # loop bound reached: give up cleanly
        send(transfer.cancel(clock()))
        result = transfer.result
    assert result is not None
    if result.outcome is Outcome.CANCELLED:
        return TransferResult(result.operation, Outcome.TIMEOUT, f"no result within {budget:.0f} s",
                              result.seq, result.total, retries=result.retries)
    return result


def _failure_text(res: TransferResult) -> str:
    where = ""
    if res.seq is not None and res.total is not None:
        where = f" at item {res.seq} of {res.total}"
    return f"{res.operation.value} failed{where}: {res.outcome.value}: {res.detail}"


def download(conn: Any, sysid: int, config: ProtocolConfig) -> list[MissionItemInt]:
    """The vehicle's mission items, or TransferError."""
    res = run(conn, Download(config), sysid, n_items_hint=64)
    if not res.ok:
        raise TransferError(sysid, _failure_text(res), res)
    return list(res.items)


def download_schedule(conn: Any, sysid: int, origin: Any, config: ProtocolConfig) -> Any:
    """Download vehicle ``sysid``'s mission and decode it (:func:`mission.items.items_to_schedule`).

    For a companion reading its own vehicle's mission; ``origin`` is the mission origin
    (:class:`mission.geodesy.Origin`). Raises TransferError or mission.items.ItemsError.
    """
    from mission.items import items_to_schedule
    return items_to_schedule(download(conn, sysid, config), origin)


def upload_verified(conn: Any, sysid: int, items: list[MissionItemInt], config: ProtocolConfig,
                    on_event: Callable[[Any], None] | None = None) -> list[MissionItemInt]:
    """Upload ``items`` and download them back; TransferError unless identical on the wire."""
    res = run(conn, Upload(items, config), sysid, n_items_hint=len(items), on_event=on_event)
    if not res.ok:
        keeps = "the vehicle keeps its previous mission" if res.outcome is not Outcome.TIMEOUT or (
            res.seq is None or res.seq < len(items) - 1) else "check with mission download"
        raise TransferError(sysid, f"{_failure_text(res)}; {keeps}", res)
    back = download(conn, sysid, config)
    if not items_wire_equal(items, back):
        diff = next((i for i, (a, b) in enumerate(zip(items, back)) if not a.wire_equal(b)), min(len(items), len(back)))
        raise TransferError(sysid, f"verification failed: downloaded {len(back)} items differ from the "
                                   f"{len(items)} uploaded, first at item {diff}")
    return back
