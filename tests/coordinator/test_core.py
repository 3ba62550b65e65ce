"""The byte-level sans-IO core on virtual time: bytes in and out on paths, against fake PX4s
(tests/coordinator/fake_px4.py) that speak real MAVLink bytes. No sockets, no sleeps."""

from __future__ import annotations

from collections.abc import Callable
from itertools import pairwise

import numpy as np
import pytest
from fake_px4 import FakePx4, spawn_origin
from test_session_fake_px4 import ORIGIN, _mission

from gcs_swarm.coordinator.core import CoordinatorCore, LinkSpec
from gcs_swarm.coordinator.paths import PATH_STALE_S, Path
from gcs_swarm.coordinator.phases import Phase, PhaseConfig
from gcs_swarm.coordinator.session import CoordinatorSession
from gcs_swarm.mavlink import FrameParser, Packer, SignatureVerifier, SigningKey, TlogWriter
from gcs_swarm.mavlink.dialect import mavlink2

KEY = SigningKey.from_hex("42" * 32)


def _path(link: int, sys_id: int) -> Path:
    return (link, (f"10.0.0.{sys_id}", 14580 + sys_id))


def run_core(core: CoordinatorCore, vehicles: dict[Path, FakePx4], t_end_s: float, *,
             alive: Callable[[Path, float], bool] = lambda path, t: True,
             dt: float = 0.05) -> tuple[float, dict[Path, list[bytes]]]:
    """Step the core and the fake vehicles on one explicit clock: each vehicle's packets go
    in on every path it owns, everything the core sends to a path goes to that path's
    vehicle. ``alive(path, t)``: False drops the path both ways (a dead radio). Returns the
    last time and what was sent on each path."""
    sent: dict[Path, list[bytes]] = {p: [] for p in vehicles}
    owners: dict[int, list[Path]] = {}
    for path, v in vehicles.items():
        owners.setdefault(id(v), []).append(path)
    distinct = {id(v): v for v in vehicles.values()}
    t = 0.0
    while t < t_end_s and not core.finished:
        for key, v in distinct.items():
            for raw in v.step(t, dt):
                for path in owners[key]:
                    if alive(path, t):
                        core.receive_datagram(raw, path, t)
        core.handle_timer(t)
        for raw, path in core.datagrams_to_send(t):
            if path not in vehicles or not alive(path, t):
                continue
            sent[path].append(raw)
            for reply in vehicles[path].receive(raw, t):
                core.receive_datagram(reply, path, t)
        t = round(t + dt, 6)
    return t, sent


def _fleet(n: int) -> tuple[CoordinatorSession, dict[Path, FakePx4]]:
    mission, start = _mission(n)
    session = CoordinatorSession(mission, config=PhaseConfig(connect_timeout_s=5.0))
    vehicles = {_path(0, i + 1): FakePx4(i + 1, spawn_origin(ORIGIN, p))
                for i, p in enumerate(start)}
    return session, vehicles


def _targets(raws: list[bytes]) -> set[int]:
    """target_system of every decoded packet that has one."""
    parser = FrameParser()
    out = set()
    for raw in raws:
        for frame in parser.feed_datagram(raw):
            target = getattr(frame.msg, "target_system", None)
            if target is not None:
                out.add(target)
    return out


def test_core_flies_a_mission_with_each_vehicle_answered_on_its_own_path() -> None:
    session, vehicles = _fleet(3)
    core = CoordinatorCore(session, [LinkSpec()])
    _, sent = run_core(core, vehicles, 200.0)
    assert session.phases.phase is Phase.DONE and session.phases.exit_code == 0
    for path, v in vehicles.items():
        # everything addressed on this path was for this vehicle (heartbeats have no target)
        assert _targets(sent[path]) == {v.sys_id}, path
        assert any(m.get_type() == "SET_POSITION_TARGET_LOCAL_NED" for m in v.received)
    assert core.unroutable == 0


def test_heartbeat_goes_out_from_the_control_tick_at_1_hz_on_every_path() -> None:
    session, vehicles = _fleet(2)
    core = CoordinatorCore(session, [LinkSpec()])
    _, sent = run_core(core, vehicles, 10.0)
    for path, raws in sent.items():
        beats = [f for raw in raws for f in FrameParser().feed_datagram(raw)
                 if f.msg_id == 0]
        assert all(f.msg.type == 6 for f in beats)  # MAV_TYPE_GCS
        # 10 s at 1 Hz, counted from when the vehicle was first heard (t = 0)
        assert len(beats) == pytest.approx(10, abs=1), path


def test_vehicle_heard_on_two_paths_flies_and_fails_over_to_the_live_one() -> None:
    """A second source address for a system id is an alternate path, never an abort: the
    vehicle keeps flying when its first path dies in the middle of the task."""
    session, vehicles = _fleet(3)
    v2 = vehicles[_path(0, 2)]
    vehicles[_path(1, 2)] = v2  # vehicle 2 also heard through a second radio (link 1)
    core = CoordinatorCore(session, [LinkSpec(), LinkSpec()])
    cut_s = 20.0  # into the task (take-off ends at about 8 s)

    def alive(path: Path, t: float) -> bool:
        return not (path == _path(0, 2) and t >= cut_s)

    _, sent = run_core(core, vehicles, 200.0, alive=alive)
    ph = session.phases
    assert ph.phase is Phase.DONE and ph.exit_code == 0, [e.text for e in ph.events]
    assert ph.lost_ids == []
    assert core.paths.switches == 1
    # after the cut (and the stale window) vehicle 2 was reached on link 1 only
    assert sent[_path(1, 2)], "the alternate path was never used"
    assert core.paths.route(2, cut_s + PATH_STALE_S + 1.0) == _path(1, 2)


def test_two_vehicles_answering_as_one_system_id_abort_with_exit_2() -> None:
    """Two different vehicles set to system id 1 (independent heartbeat sequence numbers)
    are a configuration error, told apart from one vehicle on two paths."""
    mission, start = _mission(1)
    session = CoordinatorSession(mission, config=PhaseConfig(connect_timeout_s=30.0))
    a = FakePx4(1, spawn_origin(ORIGIN, start[0]))
    b = FakePx4(1, spawn_origin(ORIGIN, [start[0][0] + 5.0, start[0][1], 0.0]))
    b.packer.mav.seq = 100  # its own sequence, as a second autopilot's would be
    core = CoordinatorCore(session, [LinkSpec(), LinkSpec()])
    run_core(core, {_path(0, 1): a, _path(1, 1): b}, 30.0)
    assert session.phases.phase is Phase.ABORTED and session.phases.exit_code == 2
    assert any("duplicate system id 1" in e.text for e in session.phases.events)


def _signed(v: FakePx4, key: SigningKey) -> FakePx4:
    v.packer = Packer(v.sys_id, 1, signing_key=key)
    v.parser = FrameParser(verifier=SignatureVerifier(key))
    return v


def test_signed_core_flies_signed_vehicles_and_drops_everything_unsigned() -> None:
    session, vehicles = _fleet(2)
    for v in vehicles.values():
        _signed(v, KEY)
    core = CoordinatorCore(session, [LinkSpec()], signing_key=KEY)
    run_core(core, vehicles, 200.0)
    assert session.phases.phase is Phase.DONE and session.phases.exit_code == 0
    assert core.parsers[0].stats.rejected == 0

    session, vehicles = _fleet(2)  # unsigned vehicles, or ones with another key
    _signed(vehicles[_path(0, 2)], SigningKey.from_hex("17" * 32))
    core = CoordinatorCore(session, [LinkSpec()], signing_key=KEY)
    run_core(core, vehicles, 10.0)
    assert session.phases.phase is Phase.ABORTED  # nobody connects within 5 s
    assert session.fleet.vehicles == {}
    assert core.parsers[0].stats.rejected > 0
    assert core.parsers[0].verifier is not None
    counters = core.parsers[0].verifier.counters.as_dict()
    assert sum(counters.values()) >= core.parsers[0].stats.rejected


class _AckingPx4(FakePx4):
    """A fake PX4 that accepts SET_MESSAGE_INTERVAL and REQUEST_MESSAGE, losing the first
    packet of each command it is sent (a lossy link: the sender must retry)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.seen_commands: list[tuple[int, float]] = []
        self._lost: set[tuple[int, float]] = set()

    def _command(self, msg, now_s):  # type: ignore[override]
        if msg.command in (511, 512):
            key = (msg.command, msg.param1)
            if key not in self._lost:
                self._lost.add(key)
                return -1  # dropped: no ACK
            self.seen_commands.append(key)
            return 0
        return super()._command(msg, now_s)

    def _ack(self, command, result):  # type: ignore[override]
        return b"" if result == -1 else super()._ack(command, result)


def test_stream_requests_are_acknowledged_one_at_a_time_and_retried() -> None:
    mission, start = _mission(2)
    session = CoordinatorSession(mission, config=PhaseConfig(connect_timeout_s=5.0))
    vehicles = {_path(0, i + 1): _AckingPx4(i + 1, spawn_origin(ORIGIN, p))
                for i, p in enumerate(start)}
    core = CoordinatorCore(session, [LinkSpec()])
    run_core(core, vehicles, 30.0)
    want = len(core.streams._plan)
    for v in vehicles.values():
        assert core.streams.done(v.sys_id)
        # each request reached the vehicle once after its first packet was lost
        assert len(v.seen_commands) == want == len(set(v.seen_commands))
        summary = core.streams.summary()[str(v.sys_id)]
        assert summary == {"results": {"accepted": want}, "failed": []}


def test_tlog_records_every_packet_in_and_out(tmp_path) -> None:
    from pymavlink import mavutil

    session, vehicles = _fleet(2)
    tlog = TlogWriter(tmp_path / "flight.tlog")
    core = CoordinatorCore(session, [LinkSpec()], tlog=tlog)
    _, sent = run_core(core, vehicles, 20.0)
    tlog.close()
    # one record per packet: a heartbeat broadcast on both paths is one packet
    beats = [sum(raw[7] == 0 and raw[8] == 0 and raw[9] == 0 for raw in raws)  # msg id 0
             for raws in sent.values()]
    assert beats[0] == beats[1] >= 19  # 1 Hz for 20 s
    n_sent = sum(len(r) for r in sent.values()) - sum(beats) + beats[0]
    n_in = core.parsers[0].stats.frames
    assert tlog.packets == n_sent + n_in
    log = mavutil.mavlink_connection(str(tmp_path / "flight.tlog"))
    senders = set()
    while (m := log.recv_match()) is not None:
        if m.get_type() == "HEARTBEAT":
            senders.add(m.get_srcSystem())
    log.close()
    assert senders == {1, 2, 245}  # both vehicles and the coordinator itself


class _DenyingPx4(FakePx4):
    """Denies every REQUEST_MESSAGE (PX4 before it has a home) and logs when each came."""

    def __init__(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kwargs)
        self.requests: list[tuple[float, float]] = []  # (time s, message id asked for)

    def _command(self, msg, now_s):  # type: ignore[override]
        if msg.command == 512:
            self.requests.append((now_s, msg.param1))
            return 2  # DENIED
        return super()._command(msg, now_s)


def test_a_denied_request_message_is_asked_again_on_time_and_given_up() -> None:
    """Between two tries of a denied REQUEST_MESSAGE nothing else may finish (the interval
    requests are answered at once): the repeat still goes out REQUEST_AGAIN_S later, within
    one control tick, and after REQUEST_TRIES tries the request ends as denied."""
    from gcs_swarm.coordinator.streams import REQUEST_AGAIN_S, REQUEST_TRIES

    mission, start = _mission(1)
    session = CoordinatorSession(mission, config=PhaseConfig(connect_timeout_s=5.0))
    v = _DenyingPx4(1, spawn_origin(ORIGIN, start[0]))
    core = CoordinatorCore(session, [LinkSpec()])
    dt = 0.05
    run_core(core, {_path(0, 1): v}, 3.0 + REQUEST_TRIES * REQUEST_AGAIN_S, dt=dt)
    for msg_id in (49.0, 242.0):
        times = [t for t, m in v.requests if m == msg_id]
        assert len(times) == REQUEST_TRIES
        gaps = [b - a for a, b in pairwise(times)]
        # asked again when due: the next tick at or after REQUEST_AGAIN_S (plus the other
        # request's ACK, answered in the same tick)
        assert all(REQUEST_AGAIN_S - 1e-9 <= g <= REQUEST_AGAIN_S + 2 * dt for g in gaps), gaps
    assert "request 242: denied" in core.streams.summary()["1"]["failed"]


def test_local_position_fast_path_leaves_the_state_the_decoded_message_would() -> None:
    """LOCAL_POSITION_NED goes from the bytes straight to the vehicle (no message object):
    the vehicle's position, velocity, times, the vehicle clock callback and the path table
    end as the decoded message through the session leaves them; a vehicle never heard by
    its HEARTBEAT stays unknown, but its path is known."""
    mission, start = _mission(2)
    fast_session = CoordinatorSession(mission)
    slow_session = CoordinatorSession(mission)
    seen: list[tuple[int, int]] = []
    core = CoordinatorCore(fast_session, [LinkSpec()],
                           on_vehicle_time=lambda sid, t_ms: seen.append((sid, t_ms)))
    parser = FrameParser()
    v = FakePx4(1, spawn_origin(ORIGIN, start[0]))
    stranger = Packer(9, 1)
    for k in range(40):
        t = 0.05 * k
        raws = v.step(t, 0.05)
        raws.append(stranger.pack(mavlink2.MAVLink_local_position_ned_message(
            k, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0)))
        for raw in raws:
            core.receive_datagram(raw, _path(0, 1), t)
            for frame in parser.feed_datagram(raw):
                slow_session.handle(frame.msg, t)
    a, b = fast_session.fleet.vehicles[1], slow_session.fleet.vehicles[1]
    assert a._local_ned == b._local_ned and a._local_ned is not None
    assert (a.position_time_s, a.position_boot_ms) == (b.position_time_s, b.position_boot_ms)
    np.testing.assert_array_equal(a.pos_enu_m, b.pos_enu_m)
    np.testing.assert_array_equal(a.vel_enu_m_s, b.vel_enu_m_s)
    # FakePx4's time_boot_ms, vehicle 1 only, from its second step (its first position comes
    # before its first HEARTBEAT: not a vehicle yet)
    assert seen == [(1, k * 50) for k in range(1, 40)]
    assert 9 not in fast_session.fleet.vehicles and core.paths.route(9, 2.0) == _path(0, 1)
    assert core.parsers[0].stats.decoded == parser.stats.decoded


def test_route_many_routes_as_route_does() -> None:
    """One path (the usual vehicle), two paths with the primary fresh, two with the primary
    stale (fails over, and counts the switch), never heard."""
    from gcs_swarm.coordinator.paths import PathTable

    def table() -> PathTable:
        t = PathTable()
        t.heard(1, _path(0, 1), 0.0)
        t.heard(2, _path(0, 2), 0.0)
        t.heard(2, _path(1, 2), 0.9)
        t.heard(2, _path(0, 2), 1.0)  # primary still fresh at 1.1 s
        t.heard(3, _path(0, 3), 0.0)
        t.heard(3, _path(1, 3), 1.0)  # primary silent since 0 s: stale at 1.1 s
        return t

    ids = [1, 2, 3, 4, 3]
    one, many = table(), table()
    assert many.route_many(ids, 1.1) == [one.route(s, 1.1) for s in ids] == [
        _path(0, 1), _path(0, 2), _path(1, 3), None, _path(1, 3)]
    assert many.switches == one.switches == 1
