"""World core with fakes, stepped explicitly (no sockets, no wall clock)."""

from __future__ import annotations

import numpy as np
import pytest
from endpoint_fakes import FakeAutopilot, fake_world

from gcs_swarm.mavlink import FrameParser, Packer
from sim_bridge.autopilot.failures import FailureKind
from sim_bridge.clock import SimClock
from sim_bridge.failures import parse_fail
from sim_bridge.world import SimConfig, World, grid_spawn, vehicle_origins


def _world(**kw: object) -> tuple[World, list[tuple[int, bytes]]]:
    sent: list[tuple[int, bytes]] = []
    config = SimConfig(**kw)  # type: ignore[arg-type]
    world = fake_world(config, lambda i, raw: sent.append((i, raw)), SimClock(1.0))
    return world, sent


def _aps(world: World) -> list[FakeAutopilot]:
    return world.autopilots  # type: ignore[return-value]


def _run(world: World, sim_s: float) -> None:
    while world.clock.now_s < sim_s - 1e-9:
        world.step()


def _decode(raws: list[bytes]) -> list[object]:
    parser = FrameParser()
    return [f.msg for raw in raws for f in parser.feed_datagram(raw)]


def test_rates_and_sim_time() -> None:
    world, sent = _world(count=2)
    _run(world, 3.0)
    assert world.steps == 750  # 250 Hz
    assert abs(world.clock.now_s - 3.0) < 1e-9
    # heartbeats at 0, 1, 2 s from each vehicle's own system id and sequence
    parser = FrameParser()
    frames = [f for _, raw in sent for f in parser.feed_datagram(raw)]
    assert sorted((f.sys_id, f.seq) for f in frames) == [(s, q) for s in (1, 2) for q in range(3)]


def test_messages_go_to_the_addressed_vehicle_and_replies_come_back() -> None:
    world, sent = _world(count=2)
    gcs = Packer(245, 190)
    arm = gcs.pack(gcs.mav.command_long_encode(2, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    wrong = gcs.pack(gcs.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    world.receive(1, FrameParser().feed_datagram(arm))
    world.receive(1, FrameParser().feed_datagram(wrong))  # for sysid 1 but on vehicle 2's link
    world.step()
    assert _aps(world)[1].armed and not _aps(world)[0].armed
    assert world.link_stats[1].misaddressed == 1
    acks = [m for m in _decode([raw for i, raw in sent if i == 1]) if m.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1 and acks[0].target_system == 245
    _run(world, 1.0)
    assert world.state.pos_enu_m[1, 2] > 0.9 and world.state.pos_enu_m[0, 2] == 0.0


def test_kill_at_sim_time_stops_motors_and_silences_the_link() -> None:
    world, sent = _world(count=2, failures=(parse_fail("2:kill@1.5s"),))
    for ap in _aps(world):
        ap.armed = True
    _run(world, 1.5)
    assert _aps(world)[1].injected == []
    world.step()
    ((failure, at_s),) = _aps(world)[1].injected
    assert failure.kind == FailureKind.KILL and at_s == pytest.approx(1.5)
    sent.clear()
    _run(world, 3.0)
    assert {i for i, _ in sent} == {0}  # vehicle 2 is silent
    assert world.state.vel_enu_m_s[1, 2] < -10.0  # falling at g
    assert world.state.pos_enu_m[0, 2] > 2.9


def test_link_loss_drops_about_the_fraction_deterministically() -> None:
    def delivered(seed: int) -> int:
        world, sent = _world(
            count=1,
            seed=seed,
            failures=(parse_fail("1:link-loss=30%@0s"),),
            physics_rate_hz=20.0,
            autopilot_every=1,
        )
        _run(world, 1000.0)  # 1000 heartbeats
        return len(sent)

    n = delivered(7)
    assert 640 <= n <= 760
    assert delivered(7) == n


def test_link_delay_holds_packets_for_the_delay_in_sim_time() -> None:
    world, sent = _world(count=1, failures=(parse_fail("1:link-delay=0.2s@0.5s"),))
    _run(world, 1.0 + 0.1)
    assert len(sent) == 1  # t=0 heartbeat; the t=1 s one is in flight
    _run(world, 1.2 + 0.005)
    assert len(sent) == 2


def test_spawn_grid_and_geodetic_origins() -> None:
    spawn = grid_spawn(5, 3.0)
    assert spawn.tolist() == [[0, 0, 0], [3, 0, 0], [6, 0, 0], [0, 3, 0], [3, 3, 0]]
    origins = vehicle_origins(spawn, (47.397742, 8.545594, 488.0))
    assert origins[0] == pytest.approx((47.397742, 8.545594, 488.0))
    # 3 m north is about 2.7e-5 degrees of latitude
    assert origins[3][0] - origins[0][0] == pytest.approx(3.0 / 111_195, rel=0.01)
    assert origins[1][1] > origins[0][1]
    with pytest.raises(ValueError):
        grid_spawn(3, 0.0)


def test_config_rejects_failures_for_missing_vehicles() -> None:
    with pytest.raises(ValueError, match="system id 5"):
        SimConfig(count=3, failures=(parse_fail("5:kill@1s"),))
    with pytest.raises(ValueError, match="spawn points"):
        SimConfig(count=3, spawn_enu_m=((0.0, 0.0, 0.0),))
    assert SimConfig(count=4).spawn_array().shape == (4, 3)
    assert np.all(SimConfig(count=1).spawn_array() == 0)
