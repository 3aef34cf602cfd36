"""One tick's telemetry of a whole swarm: every link's due streams in one batched pass.

What :meth:`VehicleNode.send_tick` does for one vehicle, done for all of them with the
per-message work batched: each link's schedule is read as before
(``Telemetry.due``); the sample-driven streams due anywhere are filled for all vehicles at
once (``sitl_mock.px4.stream_batch``); the commander's messages and the per-link ones are
filled by telemetry.py as before; every frame of the tick, on every link, is then framed
in one compiled call (``sitl_mock.io.framing``). Each link still sends one datagram, its
queued replies and STATUSTEXTs first, then the streams in telemetry.py's order,
ATTITUDE_QUATERNION last, with the link's own sequence numbers: the bytes on the wire
are those ``send_tick`` sends (tests/unit/sitl_mock/test_stream_batch.py). A vehicle whose
links are signed, or publish different contents, takes ``send_tick``.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from sitl_mock.io.framing import frame_buffers, frame_rows
from sitl_mock.io.link import frame_parts
from sitl_mock.io.vehicle import PER_LINK, VehicleNode
from sitl_mock.px4.stream_batch import FIELDS, SEND_IF, BatchFiller, payload_of
from sitl_mock.px4.telemetry import LAST_ID, STATUS_IDS, VehicleStatus
from sitl_mock.samples import SampleBlock

_CACHE_MAX = 20_000
"""Most (due streams, vehicle) row lists kept: the due patterns repeat with the schedule's
period, so this bound is only reached after many rate changes."""


class SwarmStreams:
    """Sends every vehicle's streams of a tick (:meth:`send`).

    The payload matrix holds one slot of N rows per batched stream (row slot * N + i is
    vehicle i's), then one row that is never sent, then the tick's other payloads. A link's
    frames are a row list worked out once per distinct list of due streams."""

    def __init__(self, nodes: Sequence[VehicleNode]) -> None:
        self.nodes = list(nodes)
        n = self.n = len(self.nodes)
        self._batched = [node._share_payloads for node in self.nodes]  # noqa: SLF001 - its own flag
        tels = [node.tel["api"] for node in self.nodes]
        mids = [mid for mid in FIELDS if all(t.supports(mid) for t in tels)] if n else []
        self._slot = {mid: k for k, mid in enumerate(mids)}
        self.filler = BatchFiller({mid: [payload_of(t.prebuilt(mid)) for t in tels] for mid in mids},
                                  np.array([t.origin.ned_m for t in tels], dtype=float).reshape(-1, 3),
                                  extra_rows=64)
        cls = [type(tels[0].prebuilt(mid)) for mid in mids]
        self._skip_row = len(mids) * n
        self._slot_size = np.repeat(self.filler.sizes, n).astype(np.int64)
        self._slot_msgid = np.repeat([c.id for c in cls], n).astype(np.int64)
        self._slot_crc = np.repeat([c.crc_extra for c in cls], n).astype(np.int64)
        self._masks = [(self._slot[mid], attr) for mid, attr in SEND_IF.items() if mid in self._slot]
        self._plans: dict[tuple[int, ...], tuple[np.ndarray, list[int], list[int], frozenset[int]]] = {}
        self._due_slots: dict[frozenset[int], np.ndarray] = {}
        self._own_rows: dict[tuple[tuple[int, ...], int], np.ndarray] = {}
        """Per (due streams, vehicle): that link's payload rows (slot * N + i), not to be changed."""
        self._links = [(node, link_id, link) for node, ok in zip(self.nodes, self._batched) if ok
                       for link_id, link in node.links.items()]
        self._sysid = np.array([link.codec.mav.srcSystem for _, _, link in self._links], dtype=np.int64)
        self._compid = np.array([link.codec.mav.srcComponent for _, _, link in self._links], dtype=np.int64)
        self._rows_meta(self._skip_row + 1 + 64)
        self._out, self._offsets = frame_buffers(0)

    def _rows_meta(self, capacity: int) -> None:
        """Per-row size, message id, CRC extra and validity for ``capacity`` rows: the slots',
        the never-sent row, then room for the tick's other payloads."""
        k = self._skip_row
        self._size = np.zeros(capacity, dtype=np.int64)
        self._msgid = np.zeros(capacity, dtype=np.int64)
        self._crc = np.zeros(capacity, dtype=np.int64)
        self._valid = np.ones(capacity, dtype=bool)
        self._size[:k], self._msgid[:k], self._crc[:k] = self._slot_size, self._slot_msgid, self._slot_crc
        self._valid[k] = False

    def _plan(self, key: tuple[int, ...]) -> tuple[np.ndarray, list[int], list[int], frozenset[int]]:
        """For a link's due streams ``key``: row offsets (slot * N; to add the vehicle), the
        positions and ids of the streams filled one by one, the batched ids."""
        ids = key
        plan = self._plans.get(key)
        if plan is None:
            slot, n = self._slot, self.n
            base = np.array([slot.get(mid, 0) * n for mid in ids], dtype=np.int64)
            pos = [j for j, mid in enumerate(ids) if mid not in slot]
            plan = base, pos, [ids[j] for j in pos], frozenset(mid for mid in ids if mid in slot)
            self._plans[key] = plan
        return plan

    def send(self, block: SampleBlock, status: Sequence[Callable[[], VehicleStatus]],
             extras: Sequence[list[Any]], schedule_us: int | None = None) -> None:
        """Send vehicle i's due streams from row i of ``block``, after ``extras[i]`` (its
        queued messages); ``status[i]`` builds its commander state when a message needs it."""
        t_us = block.t_us if schedule_us is None else schedule_us
        links: list[tuple[VehicleNode, str, Any, bytes, list[int]]] = []
        rows: list[np.ndarray] = []
        used: set[frozenset[int]] = set()
        py: list[tuple[int, int, bytes]] = []  # (msgid, crc extra, payload)
        first_py = self._skip_row + 1
        plan_of, own_rows = self._plan, self._own_rows
        if len(own_rows) > _CACHE_MAX:  # schedules changed often: start again
            own_rows.clear()
        for i, node in enumerate(self.nodes):
            node.set_tick(block, i, status[i])
            if not self._batched[i]:
                node.send_tick(block.sample(i), status[i], extras[i], schedule_us)
                continue
            extra = node.pending_texts(extras[i]) if (extras[i] or node.ap.statustexts) else extras[i]
            st: VehicleStatus | None = None
            shared: dict[int, int] = {}
            tels = node.tel
            for link_id, link in node.links.items():
                ids = tels[link_id].due(t_us)
                key = tuple(ids)
                base, pos, py_ids, batched = plan_of(key)
                used.add(batched)
                r = own_rows.get((key, i))
                if r is None:
                    r = own_rows[(key, i)] = base + i
                if py_ids:
                    r = r.copy()
                    tel = tels[link_id]
                    if st is None and not STATUS_IDS.isdisjoint(py_ids):
                        st = status[i]()
                    for j, mid in zip(pos, py_ids):
                        row = shared.get(mid, -1)
                        if row < 0:
                            msg = tel.build(mid, block.sample(i), st)
                            if msg is None:
                                row = self._skip_row
                            else:
                                parts = frame_parts(msg)
                                if parts is None:
                                    raise ValueError(f"stream {mid} has char fields: not framed here")
                                row = first_py + len(py)
                                py.append((parts[0], parts[1][0], parts[2]))  # the cut payload: the kernel's cut leaves it
                            if mid not in PER_LINK:
                                shared[mid] = row
                        r[j] = row
                queued = b"".join([link.codec.encode(m) for m in extra]) if extra else b""
                links.append((node, link_id, link, queued, ids))
                rows.append(r)
        due: frozenset[int] = frozenset().union(*used)
        if not links:
            return
        n_rows = first_py + len(py)
        filler, n = self.filler, self.n
        filler.grow(n_rows)
        if n_rows > len(self._valid):
            self._rows_meta(2 * n_rows)
        key = due
        due_slots = self._due_slots.get(key)
        if due_slots is None:
            due_slots = np.zeros(len(self._slot), dtype=bool)
            due_slots[[self._slot[mid] for mid in key]] = True
            self._due_slots[key] = due_slots
        filler.fill(due_slots, block)
        payload, valid, size, msgid, crc = filler.payload, self._valid, self._size, self._msgid, self._crc
        for k, attr in self._masks:
            valid[k * n:(k + 1) * n] = getattr(block, attr)
        for j, (mid, extra_crc, data) in enumerate(py):
            r = first_py + j
            payload[r, :len(data)] = np.frombuffer(data, dtype=np.uint8)
            size[r], msgid[r], crc[r] = len(data), mid, extra_crc
        frames = np.concatenate(rows)
        bounds = [0]
        for r in rows:
            bounds.append(bounds[-1] + len(r))
        if len(frames) + 1 > len(self._offsets):
            self._out, self._offsets = frame_buffers(2 * len(frames))
        out, offsets = self._out, self._offsets
        ints = np.array([link.codec.mav.seq for _, _, link, _, _ in links] + bounds, dtype=np.int64)
        counts = np.zeros(len(links), dtype=np.int64)
        frame_rows(payload, size, msgid, crc, valid, frames, ints[len(links):], ints[:len(links)],
                   self._sysid, self._compid, out, offsets, counts)
        sent = counts.tolist()
        starts = offsets[:len(frames) + 1].tolist()
        for (node, link_id, link, queued, ids), k, a, b in zip(links, sent, bounds, bounds[1:]):
            codec = link.codec
            codec.mav.seq = (codec.mav.seq + k) & 0xFF
            codec.stats.sent += k
            data = queued + out[starts[a]:starts[b]].tobytes() if k else queued
            if data:
                link.send_bytes(data)
            if link_id == "api" and ids and ids[-1] == LAST_ID:
                node.lockstep.tick_sent(node.index, (block.t_us // 1000) & 0xFFFFFFFF)
