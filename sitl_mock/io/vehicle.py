"""One vehicle's MAVLink shell: its two links, message routing and telemetry sending.

Routes each decoded message to the piece that owns it: PARAM_* to the parameter
server, MISSION_* to the mission server, TIMESYNC answered here, MAVLink FTP refused
with a NAK (sitl_mock.px4.ftp_server), SET_ATTITUDE_TARGET
to the lockstep tracker and the commander, commands to the commander; replies go back
on the link the request came from. The commander's STATUSTEXT lines go out on both
links with the next tick (PX4's mavlink_log reaches every link). What is not addressed
to the vehicle alone is forwarded to the other link, as PX4 SITL forwards. Once per tick it sends the streams due on each
link, one datagram per link, ATTITUDE_QUATERNION last; a message due on both links at a
tick is filled and packed once.
"""

from __future__ import annotations

from typing import Any, Callable

from sitl_mock.io.link import MAV, FrameParts, UdpLink, frame_parts
from sitl_mock.io.lockstep import LockstepTracker
from sitl_mock.px4.autopilot import Autopilot
from sitl_mock.px4.commands import COMMAND_TYPES, command_target_ok
from sitl_mock.px4.ftp_server import ftp_reply
from sitl_mock.px4.mission_server import MissionServer
from sitl_mock.px4.param_server import ParamServer
from sitl_mock.px4.telemetry import LAST_ID, STATUS_IDS, Telemetry, VehicleStatus, timesync_reply
from sitl_mock.samples import SampleBlock, TelemetrySample

_OTHER_LINK = {"api": "gcs", "gcs": "api"}

_UNPACKED = object()
PER_LINK = frozenset({MAV.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN})
"""Sent once per link (Telemetry.build keeps that per link): never shared between links."""

IGNORED_TYPES = frozenset({"HEARTBEAT", "SYSTEM_TIME", "STATUSTEXT", "PING", "RADIO_STATUS"})
"""Messages a vehicle receives and does not answer."""


def param_getter(server: ParamServer) -> Callable[[str, float], float]:
    """``get(name, default)`` over the parameter server (default when it lacks ``name``)."""

    return server.value_or


class VehicleNode:
    """Links + routing of vehicle ``index`` (sysid index+1)."""

    def __init__(self, index: int, autopilot: Autopilot, params: ParamServer, mission: MissionServer,
                 api: UdpLink, gcs: UdpLink, api_tel: Telemetry, gcs_tel: Telemetry,
                 lockstep: LockstepTracker) -> None:
        self.index = index
        self.sysid = index + 1
        self.ap = autopilot
        self.params = params
        self.mission = mission
        self.links = {"api": api, "gcs": gcs}
        self.tel = {"api": api_tel, "gcs": gcs_tel}
        self.lockstep = lockstep
        self._share_payloads = (not api.codec.signed and not gcs.codec.signed
                                and api_tel.same_content(gcs_tel))
        """Both links publish the same messages (same origin and covariances, unsigned): a
        message due on both at a tick is packed once."""
        self._status_fn: Callable[[], VehicleStatus] | None = None
        self._sample: TelemetrySample | None = None
        self._block: tuple[SampleBlock, int] | None = None
        self._srv_seq = 0
        self._nav_seq = 0
        self._mission_changed = False
        mission.subscribe(self._on_mission_changed)
        self._param_dirty = {link_id: True for link_id in self.links}
        """Per link: a parameter changed since its last poll (the server queues an announcement
        only for a change, and tells its subscribers first); True at start so that the first
        poll registers the link with the server."""
        params.subscribe(self._on_param_changed)

    @property
    def sample(self) -> TelemetrySample | None:
        """This tick's sample (what REQUEST_MESSAGE answers from); None before the first tick."""
        if self._sample is None and self._block is not None:
            block, i = self._block
            self._sample = block.sample(i)
        return self._sample

    def set_tick(self, block: SampleBlock, index: int, status: Callable[[], VehicleStatus]) -> None:
        """This tick's data: row ``index`` of ``block`` and the commander state's builder."""
        self._block, self._sample, self._status_fn = (block, index), None, status

    def pending_texts(self, extra: list[Any]) -> list[Any]:
        """``extra`` followed by the commander's queued STATUSTEXT lines (taken)."""
        if self.ap.statustexts:
            extra = extra + [MAV.MAVLink_statustext_message(sev, text.encode()[:50])
                             for sev, text in self.ap.statustexts]
            self.ap.statustexts.clear()
        return extra

    def _on_param_changed(self, name: str, value: Any) -> None:
        for link_id in self._param_dirty:
            self._param_dirty[link_id] = True

    def _on_mission_changed(self, mission_type: int) -> None:
        if mission_type == 0:
            self._mission_changed = True

    def mission_tick(self) -> list[Any]:
        """Keep the navigator and the mission server on the same current item.

        A GCS moving the current item (DO_SET_MISSION_CURRENT, MISSION_SET_CURRENT, a new
        upload) restarts the navigator there; items the navigator reached or left are
        reported through the server (MISSION_ITEM_REACHED, MISSION_CURRENT).
        """
        srv = self.mission
        nav = self.ap.nav
        out: list[Any] = []
        if self._mission_changed or srv.current_seq != self._srv_seq:
            self._mission_changed = False
            nav.set_current(srv.current_seq)
            nav.reached.clear()
        else:
            for seq in nav.reached:
                out += srv.item_reached(seq)
            nav.reached.clear()
            n_items = len(srv.items())
            if nav.current_seq != self._nav_seq and nav.current_seq < n_items \
                    and nav.current_seq != srv.current_seq:
                out += srv.set_current(nav.current_seq)
        self._srv_seq = srv.current_seq
        self._nav_seq = nav.current_seq
        return out

    def receive(self, link_id: str, t_us: int) -> int:
        """Read and handle every pending datagram on ``link_id``; returns messages handled."""
        link = self.links[link_id]
        msgs = link.receive()
        other = self.links[_OTHER_LINK[link_id]]
        for msg in msgs:
            if self._forwarded(msg):
                other.send_bytes(bytes(msg.get_msgbuf()))
            try:
                self._handle(msg, link_id, link, t_us)
            except Exception:  # noqa: BLE001 - a valid but hostile message must not kill the vehicle
                link.codec.stats.drop("handler_error")
        return len(msgs)

    def _forwarded(self, msg: Any) -> bool:
        """PX4 SITL starts both links with forwarding (``mavlink start ... -f``):
        Mavlink::forward_message passes a message on to the other link, bytes unchanged,
        unless it is addressed to this vehicle's system and component exactly; HEARTBEAT
        too (MAV_HB_FORW_EN, default 1). So a companion's HEARTBEAT and STATUSTEXT reach
        the GCS, and a GCS's reach the companion."""
        target = (getattr(msg, "target_system", 0), getattr(msg, "target_component", 0))
        return target != (self.sysid, self.ap.compid)

    def _handle(self, msg: Any, link_id: str, link: UdpLink, t_us: int) -> None:
        t_s = t_us / 1e6
        mtype = msg.get_type()
        if mtype == "SET_ATTITUDE_TARGET":  # every companion's, every tick: the lockstep answer
            self.lockstep.setpoint(self.index, msg.get_srcSystem(), msg.get_srcComponent(),
                                   msg.time_boot_ms)
            self.ap.handle(msg, t_s)  # a setpoint has no reply and queues no request
            return
        if mtype in IGNORED_TYPES:
            return
        if (mtype in COMMAND_TYPES and msg.command == MAV.MAV_CMD_DO_SET_MISSION_CURRENT
                and command_target_ok(msg, self.sysid, self.ap.compid)):
            link.send(self.mission.handle_set_current_command(msg))
            return
        if mtype in ParamServer.HANDLED_TYPES:
            link.send(self.params.handle(msg, t_s, link_id))
            return
        if mtype in MissionServer.HANDLED_TYPES:
            link.send(self.mission.handle(msg, t_s, link_id))
            return
        if mtype == "FILE_TRANSFER_PROTOCOL":
            link.send(ftp_reply(msg, self.sysid, self.ap.compid))
            return
        if mtype == "TIMESYNC":
            reply = timesync_reply(msg, t_us)
            if reply is not None:
                link.send([reply])
            return
        replies = self.ap.handle(msg, t_s)
        if replies:
            link.send(replies)
        if self.ap.requests or self.ap.intervals:
            self._serve_requests(link_id, link, t_us)

    def _serve_requests(self, link_id: str, link: UdpLink, t_us: int) -> None:
        tel = self.tel[link_id]
        for msgid, interval_us, req in self.ap.intervals:
            result = tel.set_interval(msgid, interval_us, t_us)
            link.send([MAV.MAVLink_command_ack_message(req.command, result, 0, 0, req.get_srcSystem(),
                                                       req.get_srcComponent())])
        self.ap.intervals.clear()
        for msgid, req in self.ap.requests:
            cmd = req.command
            src = req.get_srcSystem(), req.get_srcComponent()
            reply = None
            if tel.supports(msgid) and self.sample is not None and self._status_fn is not None:
                reply = tel.build(msgid, self.sample, self._status_fn(), requested=True)
            result = MAV.MAV_RESULT_ACCEPTED if reply is not None else MAV.MAV_RESULT_UNSUPPORTED
            out = [MAV.MAVLink_command_ack_message(cmd, result, 0, 0, src[0], src[1])]
            if reply is not None:
                out.append(reply)
            link.send(out)
        self.ap.requests.clear()

    def poll_protocols(self, t_s: float) -> None:
        """Let the param/mission servers stream what is due (PARAM_REQUEST_LIST batches...)."""
        params = self.params
        dirty = self._param_dirty
        for link_id, link in self.links.items():
            if dirty[link_id] or params.streaming(link_id):  # otherwise poll has nothing to send
                dirty[link_id] = False
                out = params.poll(t_s, link_id)
                if out:
                    link.send(out)
            more = self.mission.poll(t_s, link_id)
            if more:
                link.send(more)

    def send_tick(self, sample: TelemetrySample, status: Callable[[], VehicleStatus],
                  extra: list[Any], schedule_us: int | None = None) -> None:
        """Send the streams due now on both links (one datagram each), ATTITUDE_QUATERNION last.

        ``status`` builds the commander's state; it is called only when a message that
        carries it is due. ``schedule_us`` overrides the time the stream schedule runs on
        (the start-up hold resends the t = 0 sample on a running schedule).
        """
        self._sample, self._block, self._status_fn = sample, None, status
        st: VehicleStatus | None = None
        extra = self.pending_texts(extra)
        shared: dict[int, Any] = {}  # this tick's FrameParts (or message), packed once for both links
        share = self._share_payloads
        for link_id, link in self.links.items():
            tel = self.tel[link_id]
            codec = link.codec
            ids = tel.due(sample.t_us if schedule_us is None else schedule_us)
            if st is None and not STATUS_IDS.isdisjoint(ids):
                st = status()
            parts = [codec.encode(m) for m in extra]
            if share:
                run: list[FrameParts] = []  # consecutive FrameParts, framed in one call
                for mid in ids:
                    packed = shared.get(mid, _UNPACKED)
                    if packed is _UNPACKED:
                        msg = tel.build(mid, sample, st)
                        packed = None if msg is None else (frame_parts(msg) or msg)
                        if mid not in PER_LINK:
                            shared[mid] = packed
                    if packed is None:  # nothing new to send (a setpoint stream without setpoint)
                        continue
                    if isinstance(packed, tuple):
                        run.append(packed)
                        continue
                    if run:
                        parts.append(codec.encode_many_parts(run))
                        run = []
                    parts.append(codec.encode(packed))
                if run:
                    parts.append(codec.encode_many_parts(run))
            else:
                for mid in ids:
                    msg = tel.build(mid, sample, st)
                    if msg is not None:
                        parts.append(codec.encode(msg))
            if parts:
                link.send_bytes(b"".join(parts))
            if link_id == "api" and ids and ids[-1] == LAST_ID:
                self.lockstep.tick_sent(self.index, (sample.t_us // 1000) & 0xFFFFFFFF)
