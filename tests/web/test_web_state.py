"""The live page's messages (`gcs_swarm.web.state`, `feed`, `coverage`) built from a session
that fake PX4s fly on virtual time: positions are the vehicles', the cells tile F(t) around
their centroids, the covered ground only grows and ends where the run's coverage map does."""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import numpy as np
import shapely
from fake_px4 import run_session
from web_fleet import FIELD_M, FOOTPRINT_M, ORIGIN, moving_fleet

from gcs_swarm.coordinator.link_quality import LinkQuality
from gcs_swarm.coordinator.operator import OperatorCommand
from gcs_swarm.coordinator.phases import Phase
from gcs_swarm.coordinator.record import session_track
from gcs_swarm.coordinator.session import TickRows
from gcs_swarm.output.coverage_map import Footprint, coverage_map_for
from gcs_swarm.web.coverage import LiveCoverage
from gcs_swarm.web.feed import SessionFeed

#: the mission frame <- vehicle NED map is used in its affine form (frames.py: 1.6 mm at
#: 100 m from the vehicle's origin) and the page gets mm (state.DECIMALS): 1 cm bounds both
POSITION_TOL_M = 0.01
STATE_PERIOD_S = 0.2  # a state every 0.2 s of the run's clock: the 5 Hz


def _fly_with_states(on_state=None, operator=None):
    """Fly the fake mission; a state message every STATE_PERIOD_S of mission time, each with
    the vehicles' true positions (their own kinematics) at that moment."""
    session, vehicles = moving_fleet()
    clock = {"t": 0.0}
    quality = LinkQuality()  # counted as the core does, from each packet's sequence number
    handle = session.handle

    def counted(msg, now_s: float) -> None:
        quality.note(msg.get_srcSystem(), msg.get_srcComponent(), msg.get_seq())
        handle(msg, now_s)

    session.handle = counted  # type: ignore[method-assign]
    feed = SessionFeed(session, lambda: clock["t"], link_quality=quality)
    states: list[tuple[dict, dict[int, np.ndarray]]] = []
    next_s = [0.0]

    def tick(t: float) -> None:
        clock["t"] = t
        if operator is not None:
            operator(session, t)
        if t + 1e-9 >= next_s[0]:
            next_s[0] += STATE_PERIOD_S
            msg = json.loads(json.dumps(feed.state()))  # what goes on the wire
            truth = {v.sys_id: v.enu_in(ORIGIN) for v in vehicles}
            states.append((msg, truth))
            if on_state is not None:
                on_state(session, msg)

    run_session(session, vehicles, 300.0, tick)
    return session, feed, states


def test_positions_are_the_vehicles_and_the_cells_tile_f_around_their_centroids() -> None:
    checked_cells = []

    def check(session, msg) -> None:
        fleet = session.fleet
        for v in msg["vehicles"]:
            proxy = fleet.vehicles[v["sys_id"]]
            if proxy.pos_enu_m is None:
                assert v["pos_enu_m"] is None
                continue
            # exactly the coordinator's telemetry (what the control law flies on), to the mm
            assert np.allclose(v["pos_enu_m"], proxy.pos_enu_m, atol=0.5e-3)
        cmd = session.stats.last_command
        if msg["phase"] != "run" or cmd is None or not cmd.sys_ids:
            return
        cells = {c["sys_id"]: c for c in msg["cells"]}
        assert sorted(cells) == sorted(cmd.sys_ids)
        region = session.loop.motion.region_at(cmd.t_s)
        f_area = shapely.Polygon(region.vertices_m[:, :2]).area
        total = 0.0
        for k, sid in enumerate(cmd.sys_ids):
            cell = shapely.Polygon(cells[sid]["cell_m"])
            assert np.allclose(cells[sid]["centroid_m"], cmd.centroid_m[k], atol=0.5e-3)
            # a Voronoi cell holds its generator (every vehicle here is inside F(t))
            assert cell.buffer(1e-3).contains(shapely.Point(cmd.pos_m[k, :2]))
            total += cell.area
        # the cells partition F(t): their areas add up to its area (mm rounding of vertices)
        assert math.isclose(total, f_area, rel_tol=1e-3)
        checked_cells.append(msg["t_s"])

    session, _feed, states = _fly_with_states(check)
    assert session.phases.phase is Phase.DONE
    assert len(checked_cells) >= 100  # (30 s of task at 5 Hz: the checks ran)
    run = [(m, truth) for m, truth in states if m["phase"] == "run"]
    for msg, truth in run:
        assert len(msg["vehicles"]) == 3
        for v in msg["vehicles"]:
            # and the vehicles' true positions: the fake reports them every 50 ms step, so
            # they are at most one step of travel (u_max 3 m/s x 0.05 s) behind
            assert np.linalg.norm(np.array(v["pos_enu_m"]) - truth[v["sys_id"]]) <= (
                3.0 * 0.05 + POSITION_TOL_M)
            assert v["status"] == "flying" and v["mode"] == "offboard" and v["armed"]
            assert v["loss_fraction"] == 0.0  # in-memory link: nothing lost
            assert v["link_age_s"] is not None and v["link_age_s"] <= 1.0  # 1 Hz heartbeats
            assert len(v["trail_m"]) >= 1
    # F(t) now: the square at its task time, carried east (30 m at 1 m/s, rest to rest)
    motion = session.loop.motion
    west = []
    for msg, _ in run:
        assert np.allclose(msg["region_m"], motion.region_at(msg["task_s"]).vertices_m[:, :2],
                           atol=0.5e-3)
        west.append(np.array(msg["region_m"])[:, 0].min())
    assert west[0] < 0.5 and west[-1] > 25.0 and all(np.diff(west) >= 0)


def test_covered_ground_only_grows_and_ends_as_the_runs_coverage_map() -> None:
    session, feed, states = _fly_with_states()
    areas = [m["coverage"]["covered_m2"] for m, _ in states]
    assert all(np.diff(areas) >= 0)
    run_areas = [m["coverage"]["covered_m2"] for m, _ in states if m["phase"] == "run"]
    assert run_areas[-1] > run_areas[0] + 100.0  # F sweeps 30 m x 12 m: it grew
    # the same footprints, densification and grid (a 42 x 12 m field is far below MAX_CELLS:
    # the final map's 0.25 m): the live grid ends exactly on the run's coverage map
    final = coverage_map_for(session.mission, session_track(session))
    assert feed.coverage.cell_m == final.cell_m
    assert np.array_equal(feed.coverage.covered & feed.coverage.in_field, final.counts > 0)
    assert feed.coverage.fraction == final.covered_fraction
    cov = feed.coverage_message()
    bits = np.unpackbits(np.frombuffer(base64.b64decode(cov["bits"]),
                                       dtype=np.uint8))[: feed.coverage.nx * feed.coverage.ny]
    assert np.array_equal(bits.reshape(feed.coverage.ny, feed.coverage.nx).astype(bool),
                          final.counts > 0)


def test_landed_vehicle_shows_returning_then_landed_while_the_others_fly() -> None:
    sent = []

    def operator(session, t: float) -> None:
        if (not sent and session.phases.phase is Phase.RUN
                and session.phases.task_time_s(t) >= 5.0):
            reply = session.operator_command(t, OperatorCommand("land", 2))
            assert reply.accepted, reply.text
            sent.append(t)

    _session, _feed, states = _fly_with_states(operator=operator)
    after = [m for m, _ in states if sent and m["t_s"] > sent[0] and m["phase"] == "run"]
    status = [{v["sys_id"]: v["status"] for v in m["vehicles"]} for m in after]
    assert status[0][2] == "returning"
    assert any(s[2] == "landed" for s in status)
    assert all(s[1] == "flying" and s[3] == "flying" for s in status)
    # vehicle 2 left the partition: the cells are the other two's from the next tick on
    assert all(sorted(c["sys_id"] for c in m["cells"]) == [1, 3] for m in after[1:])


def test_scene_has_the_field_the_planned_path_and_the_grid() -> None:
    session, _vehicles = moving_fleet(frame="geodetic")
    feed = SessionFeed(session, lambda: 0.0)
    scene = json.loads(json.dumps(feed.scene()))
    assert scene["frame"] == "geodetic"
    assert scene["origin"] == {"lat_deg": ORIGIN.lat_deg, "lon_deg": ORIGIN.lon_deg,
                               "alt_m": ORIGIN.alt_m}
    assert scene["field_m"] == [p[:2] for p in FIELD_M]
    path = np.array(scene["path_m"])
    assert np.allclose(path[0], [6.0, 6.0]) and np.allclose(path[-1], [36.0, 6.0])  # F's centre
    grid = scene["coverage_grid"]
    assert (grid["nx"], grid["ny"], grid["cell_m"]) == (168, 48, 0.25)  # 42 x 12 m at 0.25 m
    assert scene["vehicle_count"] == 3


def _rows(track_xy: np.ndarray, t0: float = 0.0, dt: float = 0.05) -> TickRows:
    rows = TickRows()
    for k, xy in enumerate(track_xy):
        rows.add_tick(t0 + k * dt, (1,), np.array([[xy[0], xy[1], 2.0]]), np.zeros((1, 3)))
    return rows


def test_live_coverage_of_a_straight_pass_is_the_swept_rectangle() -> None:
    field = np.array([[0, 0], [40, 0], [40, 20], [0, 20]], dtype=float)
    cov = LiveCoverage(field, (), Footprint(FOOTPRINT_M / 2))
    # one vehicle flies y = 10 from x = 5 to x = 25 in 1 m steps (ticks), read in two parts
    xs = np.arange(5.0, 25.0 + 1e-9, 1.0)
    rows = _rows(np.column_stack([xs, np.full_like(xs, 10.0)]))
    half = TickRows()
    for t, ids, pos, vel in rows.ticks_from(0)[:10]:
        half.add_tick(t, ids, pos, vel)
    assert cov.update(half) and cov.version == 1
    first = cov.covered_m2
    assert not cov.update(half)  # nothing new
    for t, ids, pos, vel in rows.ticks_from(10):
        half.add_tick(t, ids, pos, vel)
    assert cov.update(half)
    # the swept footprint: (20 m + 4 m) x 4 m, the pass joined across the two updates (no gap
    # between tick 9 and 10); cell centres decide, so the edge is within one cell all round
    exact = (20.0 + FOOTPRINT_M) * FOOTPRINT_M
    perimeter = 2 * (20.0 + FOOTPRINT_M + FOOTPRINT_M)
    assert abs(cov.covered_m2 - exact) <= perimeter * cov.cell_m
    assert cov.covered_m2 > first
    ys, xs_c = np.nonzero(cov.covered)
    assert (cov.origin_m[1] + (ys + 0.5) * cov.cell_m).min() >= 10.0 - FOOTPRINT_M / 2
    assert (cov.origin_m[0] + (xs_c + 0.5) * cov.cell_m).max() <= 25.0 + FOOTPRINT_M / 2


def test_live_coverage_turns_a_square_footprint_with_the_commanded_heading() -> None:
    field = np.array([[0, 0], [40, 0], [40, 40], [0, 40]], dtype=float)
    north = LiveCoverage(field, (), Footprint(2.0))
    turned = LiveCoverage(field, (), Footprint(2.0))
    rows = _rows(np.array([[20.0, 20.0]]))
    north.update(rows)
    # heading 45 degrees: the square's corners point along the axes; same area, other cells
    turned.update(rows, [(0.0, math.pi / 2 - math.radians(45.0))])
    assert abs(north.covered_m2 - 16.0) <= 16 * north.cell_m
    assert abs(turned.covered_m2 - 16.0) <= 16 * turned.cell_m
    corner = (int((21.9 - north.origin_m[1]) / north.cell_m),
              int((21.9 - north.origin_m[0]) / north.cell_m))
    assert north.covered[corner] and not turned.covered[corner]  # (21.9, 21.9) is 2.7 m out


def test_a_replayed_survey_draws_the_f_the_control_loop_flew() -> None:
    """`watch` has no session: its F(t) must be the one `fly`'s control loop planned (from
    the lane end nearest the team's start), not any plan of the same field."""
    from concurrent.futures import ThreadPoolExecutor

    from gcs_swarm.coordinator.loop import ControlLoop
    from gcs_swarm.mission.loader import load_mission
    from gcs_swarm.web.replay import flown_motion

    mission = load_mission(Path(__file__).parents[2] / "missions/examples/rectangular-plot.yaml")
    with ThreadPoolExecutor(1) as pool:
        loop = ControlLoop(mission, replan_executor=pool)
        replayed = flown_motion(mission)
        assert replayed.end_s == loop.motion.end_s
        for t in np.linspace(0.0, float(replayed.end_s or 0.0), 7):
            assert np.allclose(replayed.region_at(t).vertices_m,
                               loop.motion.region_at(t).vertices_m, atol=1e-9)
        loop.close()
