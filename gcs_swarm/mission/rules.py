"""Cross-field mission rules, and the build from validated models into frozen domain objects.

Everything here runs after ``schema`` has checked types and per-key ranges, so values are
known to be well-typed; what is left are rules that relate keys (condition 26, r_c > r_s,
polygon geometry, failures within the team and the mission time, connection URLs).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gcs_swarm.errors import GeometryError, MissionError
from gcs_swarm.mission.domain import (
    BarrierTask,
    Box,
    ControlConfig,
    ExtrudedPolygon,
    FailureEvent,
    FloatArray,
    LinkFaultRule,
    Mission,
    Origin,
    PathTask,
    SweepTask,
    Task,
    TrackingGains,
    VehicleTeam,
    frozen_array,
)
from gcs_swarm.mission.located import MissionWarning, num
from gcs_swarm.mission.located import Where as _Where
from gcs_swarm.mission.schema import (
    ControlDoc,
    MissionDoc,
    PathDoc,
    RandomPositionsDoc,
    SweepDoc,
    TaskDoc,
    VehiclesDoc,
)
from gcs_swarm.mission.survey_rules import build_survey
from gcs_swarm.mission.yaml_lines import KeyPath, LineMap

__all__ = ["MissionWarning", "build_mission", "check_polygon", "num", "random_box_positions"]

_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
# Cross-section coordinates (u, v) of each sweep axis: a right-handed cycle (domain.py).
_CROSS_AXES = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}


def build_mission(
    doc: MissionDoc, file: str, lines: LineMap, warnings: list[MissionWarning] | None = None
) -> Mission:
    """Check the cross-field rules and build the frozen Mission (raises MissionError).

    Warnings (legal but probably unwise settings) are appended to ``warnings`` if given.
    """
    where = _Where(file, lines)
    if doc.frame == "geodetic" and doc.task.survey is None:
        raise where.error(
            ("frame",),
            "'geodetic' is for survey tasks (barrier, sweep and path tasks are given in local "
            "ENU metres: use frame: local, with an origin if needed)",
        )
    team = _build_team(doc.vehicles, doc.seed, where)
    control = _build_control(doc.control, team, where)
    origin = None if doc.origin is None else Origin(doc.origin.lat, doc.origin.lon, doc.origin.alt)
    task: Task
    if doc.task.survey is not None and _task_names(doc.task) == ["survey"]:
        survey = build_survey(
            doc.task.survey, doc.frame, doc.origin, team, control, where, doc.vehicles.endurance
        )
        task, origin = survey.task, survey.origin
        if team.footprint_width_m is None:
            # Coverage figures read the team's footprint: the camera's at survey altitude.
            team = dataclasses.replace(team, footprint_width_m=task.footprint_width_m)
    else:
        task = _build_task(doc.task, team, control, where)
    failures = _build_failures(doc, team, where)
    links = _build_links(doc, team, where)
    connections = _check_connections(doc.connections, where)
    if warnings is not None:
        warnings.extend(where.warnings)
    return Mission(
        name=doc.name if doc.name is not None else Path(file).stem,
        source=file,
        frame=doc.frame,
        vehicles=team,
        control=control,
        task=task,
        duration_s=doc.duration,
        seed=doc.seed,
        origin=origin,
        end_action=doc.end_action,
        failures=failures,
        links=links,
        connections=connections,
    )


def random_box_positions(
    count: int, min_m: Sequence[float], max_m: Sequence[float], seed: int
) -> FloatArray:
    """``count`` ENU positions (m) drawn uniformly in the box, from ``default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    return rng.uniform(np.asarray(min_m, float), np.asarray(max_m, float), size=(count, 3))


def _build_team(doc: VehiclesDoc, mission_seed: int, where: _Where) -> VehicleTeam:
    base: KeyPath = ("vehicles",)
    positions: FloatArray
    if isinstance(doc.initial_positions, RandomPositionsDoc):
        box = doc.initial_positions.random_box
        for axis, (low, high) in zip("xyz", zip(box.min, box.max, strict=True), strict=True):
            if low > high:
                raise where.error(
                    (*base, "initial_positions", "random_box", "max"),
                    f"max {axis} {num(high)} is below min {axis} {num(low)}",
                )
        seed = mission_seed if box.seed is None else box.seed
        positions = random_box_positions(doc.count, box.min, box.max, seed)
    else:
        if len(doc.initial_positions) != doc.count:
            raise where.error(
                (*base, "initial_positions"),
                f"has {len(doc.initial_positions)} positions but vehicles.count is {doc.count}",
            )
        positions = np.array(doc.initial_positions, dtype=float)
    if doc.comm_range <= doc.sensing_range:
        raise where.error(
            (*base, "comm_range"),
            f"{num(doc.comm_range)} m must exceed vehicles.sensing_range "
            f"{num(doc.sensing_range)} m (r_c > r_s, section 4)",
        )
    return VehicleTeam(
        count=doc.count,
        initial_positions_m=frozen_array(positions, (3,)),
        max_speed_m_s=doc.max_speed,
        sensing_range_m=doc.sensing_range,
        comm_range_m=doc.comm_range,
        footprint_width_m=doc.footprint_width,
    )


def _vec3(values: Sequence[float]) -> tuple[float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]))


def _build_control(doc: ControlDoc, team: VehicleTeam, where: _Where) -> ControlConfig:
    if doc.law == "repulsive" and doc.repulsion is None:
        raise where.error(
            ("control", "repulsion"),
            "required when control.law is 'repulsive': {gains: [kx, ky, kz], distance: d_c}",
        )
    if doc.law == "bounded":
        bound_m_s = float(np.linalg.norm(doc.gains))
        # eq. 18: |u| <= |diag K|; a small margin absorbs the paper's rounding (2.598 -> 2.6).
        if bound_m_s > team.max_speed_m_s * (1 + 1e-9):
            raise where.error(
                ("control", "gains"),
                f"the bounded law's speed bound |K| = {bound_m_s:.3g} m/s (eq. 18) exceeds "
                f"vehicles.max_speed {num(team.max_speed_m_s)} m/s (constraint 11)",
            )
    tracking = TrackingGains()
    if doc.tracking is not None:
        t = doc.tracking
        tracking = TrackingGains(_vec3(t.l1), _vec3(t.l2), _vec3(t.lij), t.mu1, t.mu2)
    repulsion_gains = (0.0, 0.0, 0.0)
    repulsion_distance_m = ControlConfig.repulsion_distance_m
    if doc.repulsion is not None:
        repulsion_gains = _vec3(doc.repulsion.gains)
        repulsion_distance_m = doc.repulsion.distance
    return ControlConfig(
        law=doc.law,
        gain_diag=_vec3(doc.gains),
        gamma=doc.gamma,
        repulsion_gain_diag=repulsion_gains,
        repulsion_distance_m=repulsion_distance_m,
        rate_hz=doc.rate_hz,
        setpoint=doc.setpoint,
        tracking=tracking,
        heading_deg=None if doc.heading == "auto" else float(doc.heading),
    )


def check_polygon(vertices: Sequence[Sequence[float]], path: KeyPath, where: _Where) -> FloatArray:
    """A planar, simple polygon of >= 3 distinct vertices (m), or a MissionError at ``path``."""
    if len(vertices) < 3:
        raise where.error(path, f"a polygon needs at least 3 vertices, got {len(vertices)}")
    # Imported here: geometry is the one authority on what a valid region is.
    from gcs_swarm.geometry.region import PlanarRegion

    try:
        PlanarRegion(np.array(vertices, dtype=float))
    except GeometryError as exc:
        raise where.error(path, f"invalid polygon: {exc}") from None
    return frozen_array(vertices, (3,))


_TASK_NAMES = ("barrier", "sweep", "path", "survey")


def _task_names(doc: TaskDoc) -> list[str]:
    return [name for name in _TASK_NAMES if getattr(doc, name) is not None]


def _build_task(doc: TaskDoc, team: VehicleTeam, control: ControlConfig, where: _Where) -> Task:
    given = _task_names(doc)
    if len(given) != 1:
        got = "none" if not given else " and ".join(given)
        at: KeyPath = ("task",) if not given else ("task", given[1])
        error = where.error(at, f"expected exactly one of {', '.join(_TASK_NAMES)}; got {got}")
        raise MissionError(error.file, error.line, "task", error.message)
    if doc.barrier is not None:
        polygon = check_polygon(doc.barrier.polygon, ("task", "barrier", "polygon"), where)
        return BarrierTask(polygon)
    if doc.sweep is not None:
        return _build_sweep(doc.sweep, team, control, where)
    assert doc.path is not None
    return _build_path(doc.path, team, where)


def _condition_26(speed_m_s: float, path: KeyPath, team: VehicleTeam, where: _Where) -> None:
    if speed_m_s > team.max_speed_m_s:
        raise where.error(
            path,
            f"{num(speed_m_s)} m/s exceeds vehicles.max_speed {num(team.max_speed_m_s)} m/s "
            "(condition 26)",
        )


def _build_sweep(
    doc: SweepDoc, team: VehicleTeam, control: ControlConfig, where: _Where
) -> SweepTask:
    base: KeyPath = ("task", "sweep")
    if not doc.volume:
        raise where.error((*base, "volume"), "the volume needs at least one box or extrude")
    axis = _AXIS_INDEX[doc.axis]
    pieces: list[Box | ExtrudedPolygon] = []
    spans: list[tuple[float, float]] = []
    for index, piece in enumerate(doc.volume):
        at: KeyPath = (*base, "volume", index)
        if (piece.box is None) == (piece.extrude is None):
            got = "none" if piece.box is None else "both"
            raise where.error(at, f"expected exactly one of box, extrude; got {got}")
        if piece.box is not None:
            for name, low, high in zip("xyz", piece.box.min, piece.box.max, strict=True):
                if low >= high:
                    raise where.error(
                        (*at, "box", "max"),
                        f"max must exceed min on every axis: {name} max {num(high)} <= "
                        f"min {num(low)}",
                    )
            pieces.append(Box(frozen_array(piece.box.min), frozen_array(piece.box.max)))
            spans.append((piece.box.min[axis], piece.box.max[axis]))
        else:
            assert piece.extrude is not None
            ext = piece.extrude
            if ext.to <= ext.from_:
                raise where.error(
                    (*at, "extrude", "to"), f"{num(ext.to)} must exceed from {num(ext.from_)}"
                )
            u_axis, v_axis = _CROSS_AXES[doc.axis]
            lifted = np.zeros((len(ext.outline), 3))
            lifted[:, axis] = ext.from_
            if ext.outline:
                lifted[:, u_axis] = [uv[0] for uv in ext.outline]
                lifted[:, v_axis] = [uv[1] for uv in ext.outline]
            check_polygon(lifted.tolist(), (*at, "extrude", "outline"), where)
            pieces.append(ExtrudedPolygon(frozen_array(ext.outline, (2,)), ext.from_, ext.to))
            spans.append((ext.from_, ext.to))
    low = min(s[0] for s in spans)
    high = max(s[1] for s in spans)
    for key, value in (("start", doc.start), ("end", doc.end)):
        if not low <= value <= high:
            raise where.error(
                (*base, key),
                f"{num(value)} lies outside the volume's extent {num(low)}..{num(high)} "
                f"along {doc.axis}",
            )
    if doc.end == doc.start:
        raise where.error(
            (*base, "end"),
            f"equals task.sweep.start ({num(doc.start)}): a sweep must move "
            "(use a barrier task for a static region)",
        )
    gap = _first_gap(spans, min(doc.start, doc.end), max(doc.start, doc.end))
    if gap is not None:
        raise where.error(
            (*base, "volume"),
            f"has no cross-section between {doc.axis} = {num(gap[0])} and {num(gap[1])}, "
            "which the sweep crosses (F(t) would be empty)",
        )
    _condition_26(doc.speed, (*base, "speed"), team, where)
    if control.law != "linear":
        limit_m_s = control.gain_diag[axis]
        # tanh < 1: the attraction term cannot move a vehicle faster than k along the axis.
        if doc.speed >= limit_m_s:
            raise where.error(
                (*base, "speed"),
                f"{num(doc.speed)} m/s is not below the {control.law} law's limit along "
                f"{doc.axis}, control.gains[{axis}] = {num(limit_m_s)} m/s: the vehicles "
                "could not keep up with F(t)",
            )
    return SweepTask(tuple(pieces), doc.axis, doc.speed, doc.start, doc.end)


def _first_gap(
    spans: list[tuple[float, float]], low: float, high: float
) -> tuple[float, float] | None:
    """The first stretch of [low, high] that no span covers, if any."""
    reach = low
    for start, end in sorted(spans):
        if start > reach and reach < high:
            return (reach, min(start, high))
        reach = max(reach, end)
    return None if reach >= high else (reach, high)


def _build_path(doc: PathDoc, team: VehicleTeam, where: _Where) -> PathTask:
    base: KeyPath = ("task", "path")
    vertices = check_polygon(doc.polygon, (*base, "polygon"), where)
    if len(doc.waypoints) < 2:
        raise where.error(
            (*base, "waypoints"), f"a path needs at least 2 waypoints, got {len(doc.waypoints)}"
        )
    for index in range(1, len(doc.waypoints)):
        if doc.waypoints[index] == doc.waypoints[index - 1]:
            raise where.error(
                (*base, "waypoints", index), f"repeats waypoint {index - 1}: {doc.waypoints[index]}"
            )
    _condition_26(doc.speed, (*base, "speed"), team, where)
    field = None
    if doc.field is not None:
        field = check_polygon(doc.field, (*base, "field"), where)
    return PathTask(
        vertices_m=vertices,
        waypoints_m=frozen_array(doc.waypoints, (3,)),
        speed_m_s=doc.speed,
        max_accel_m_s2=doc.max_accel,
        field_m=field,
    )


def _build_failures(doc: MissionDoc, team: VehicleTeam, where: _Where) -> tuple[FailureEvent, ...]:
    events: list[FailureEvent] = []
    first_index: dict[int, int] = {}
    for index, failure in enumerate(doc.failures):
        at: KeyPath = ("failures", index)
        if not 1 <= failure.vehicle <= team.count:
            raise where.error(
                (*at, "vehicle"),
                f"system id {failure.vehicle} is outside the team's 1..{team.count}",
            )
        if failure.vehicle in first_index:
            earlier = first_index[failure.vehicle]
            raise where.error(
                (*at, "vehicle"),
                f"system id {failure.vehicle} already fails in failures[{earlier}]",
            )
        if not 0 <= failure.kill_at <= doc.duration:
            raise where.error(
                (*at, "kill_at"),
                f"{num(failure.kill_at)} s is outside the mission's 0..{num(doc.duration)} s "
                "(duration)",
            )
        first_index[failure.vehicle] = index
        events.append(FailureEvent(vehicle_index=failure.vehicle - 1, at_s=failure.kill_at))
    return tuple(events)


def _build_links(doc: MissionDoc, team: VehicleTeam, where: _Where
                 ) -> tuple[LinkFaultRule, ...]:
    """``world: links:``: each rule's combination checked as the simulator's link model
    would (located here, so a bad one never reaches the simulator's command line)."""
    if doc.world is None:
        return ()
    rules = []
    for index, link in enumerate(doc.world.links):
        at: KeyPath = ("world", "links", index)
        if link.vehicle is not None and not 1 <= link.vehicle <= team.count:
            raise where.error((*at, "vehicle"), f"system id {link.vehicle} is outside the "
                              f"team's 1..{team.count}")
        ge = link.gemodel
        if ge is not None and link.loss:
            raise where.error((*at, "gemodel"), "give either loss (independent) or gemodel "
                              "(bursty), not both")
        if ge is not None and ge.p > 0 and ge.r == 0:
            raise where.error((*at, "gemodel", "r"), "must be > 0 when p is (else the link "
                              "never leaves its bad state)")
        if link.jitter > link.delay:
            raise where.error((*at, "jitter"), f"{num(link.jitter)} s is more than the delay "
                              f"{num(link.delay)} s (a packet cannot arrive before it is sent)")
        if link.reorder and not link.delay:
            raise where.error((*at, "reorder"), "needs a delay: the reordered packets are "
                              "those that skip it (as netem's reorder)")
        for k, (start, end) in enumerate(link.blackholes):
            if not 0 <= start < end:
                raise where.error((*at, "blackholes", k), f"[{num(start)}, {num(end)}] is not "
                                  "a window [start, end] of mission time, s")
        rules.append(LinkFaultRule(
            sys_id=link.vehicle, direction=link.direction, loss=link.loss,
            gemodel=None if ge is None else (ge.p, ge.r, ge.loss_bad, ge.loss_good),
            duplicate=link.duplicate, reorder=link.reorder, delay_s=link.delay,
            jitter_s=link.jitter,
            blackholes_s=tuple((float(a), float(b)) for a, b in link.blackholes)))
    return tuple(rules)


def _check_connections(urls: Sequence[str], where: _Where) -> tuple[str, ...]:
    if not urls:
        return ()
    # Imported here (only when needed): the link layer is the one authority on URL syntax.
    from gcs_swarm.mavlink.url import parse_url

    seen: dict[str, int] = {}
    for index, url in enumerate(urls):
        try:
            parse_url(url)
        except ValueError as exc:
            raise where.error(("connections", index), str(exc)) from None
        if url in seen:
            raise where.error(("connections", index), f"{url!r} repeats connections[{seen[url]}]")
        seen[url] = index
    return tuple(urls)
