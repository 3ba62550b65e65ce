"""Frozen domain objects every command works from.

The YAML loader (`gcs_swarm.mission.loader`) validates a mission file once and turns it into
these objects; nothing downstream re-validates or reads YAML. Positions are in the mission
world frame: local ENU metres (x east, y north, z up). Arrays are read-only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

ControlLawName = Literal["linear", "bounded", "repulsive"]
SetpointForm = Literal["velocity", "position", "attitude"]
SweepAxis = Literal["x", "y", "z"]
EndAction = Literal["land", "rtl", "hold"]


def frozen_array(values: object, shape_tail: tuple[int, ...] | None = None) -> FloatArray:
    """Return a read-only float64 copy of ``values`` (optionally checking trailing shape)."""
    arr = np.array(values, dtype=np.float64)
    if shape_tail is not None and arr.shape[-len(shape_tail) :] != shape_tail:
        raise ValueError(f"expected shape (..., {shape_tail}), got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Origin:
    """Geodetic origin of the mission frame: WGS-84 latitude/longitude in degrees, altitude AMSL."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    #: where it came from: "mission" (the file's ``origin``) or "field" (no origin given:
    #: the survey field's first vertex, on the ground)
    source: Literal["mission", "field"] = "mission"


@dataclass(frozen=True)
class VehicleTeam:
    """The team: count, start positions and the homogeneous limits of eq. 2 and 11."""

    count: int
    initial_positions_m: FloatArray  # (count, 3) ENU
    max_speed_m_s: float  # u_max, eq. 11
    sensing_range_m: float  # r_s
    comm_range_m: float  # r_c, eq. 2
    footprint_width_m: float | None = None  # ground camera footprint (square), if any


@dataclass(frozen=True)
class TrackingGains:
    """Section 8.2's sliding-mode tracking law (eq. 42-45): diagonal gains and slopes."""

    l1_diag: tuple[float, float, float] = (2.0, 2.5, 3.0)
    l2_diag: tuple[float, float, float] = (2.5, 3.0, 4.0)
    lij_diag: tuple[float, float, float] = (1.0, 1.0, 1.0)
    mu1: float = 2.0
    mu2: float = 1.5


@dataclass(frozen=True)
class ControlConfig:
    """Which control law (eq. 16, 17 or 37), its gains, and how often it runs.

    ``gain_diag`` is K-bar for the linear law (eq. 16) and K for the bounded laws (eq. 17, 37).
    """

    law: ControlLawName
    gain_diag: tuple[float, float, float]
    gamma: float = 1.0
    repulsion_gain_diag: tuple[float, float, float] = (0.0, 0.0, 0.0)  # K_ij, eq. 37
    repulsion_distance_m: float = 0.5  # d_c, eq. 37
    rate_hz: float = 20.0
    setpoint: SetpointForm = "velocity"
    tracking: TrackingGains = field(default_factory=TrackingGains)
    #: compass heading (deg, 0 = north) every vehicle is commanded to hold in offboard;
    #: None: a survey's lane heading, north otherwise
    heading_deg: float | None = None


@dataclass(frozen=True)
class BarrierTask:
    """A static planar region B given by its vertices e1..el (eq. 12)."""

    vertices_m: FloatArray  # (l, 3)


@dataclass(frozen=True)
class Box:
    """An axis-aligned box, one piece of a sweep volume."""

    min_m: FloatArray  # (3,)
    max_m: FloatArray  # (3,)


@dataclass(frozen=True)
class ExtrudedPolygon:
    """A polygon in the cross-section plane, extruded along the sweep axis.

    ``outline_m`` holds (u, v) vertices in the cross-section coordinates of the sweep axis
    (axis x: (y, z); axis y: (z, x); axis z: (x, y), a right-handed cycle), and the prism spans
    ``start_m..end_m`` along the axis.
    """

    outline_m: FloatArray  # (k, 2)
    start_m: float
    end_m: float


@dataclass(frozen=True)
class SweepTask:
    """Sweep a volume S (a union of pieces) with its cross-section F(t) (eq. 25-27).

    F(t) = {q in S : q[axis] = s(t)}, s(t) = start_m + direction * speed * t, held at end_m.
    """

    volume: tuple[Box | ExtrudedPolygon, ...]
    axis: SweepAxis
    speed_m_s: float  # g0, eq. 27
    start_m: float
    end_m: float

    @property
    def direction(self) -> float:
        """+1 when sweeping towards increasing axis coordinate, else -1."""
        return 1.0 if self.end_m >= self.start_m else -1.0


@dataclass(frozen=True)
class PathTask:
    """A planar region translated along waypoints (lawn-mower patterns, transit).

    ``vertices_m`` is F(0); the region moves so that it is displaced by
    ``waypoints_m[k] - waypoints_m[0]`` when it reaches waypoint k, at ``speed_m_s`` with
    acceleration bounded by ``max_accel_m_s2``. ``field_m`` is the ground area the sweep
    must cover, if any (used for coverage figures).
    """

    vertices_m: FloatArray  # (l, 3)
    waypoints_m: FloatArray  # (k, 3)
    speed_m_s: float
    max_accel_m_s2: float = 1.0
    field_m: FloatArray | None = None  # (j, 3) ground polygon


@dataclass(frozen=True)
class Obstacle:
    """A known obstacle (pole, tree, pivot): ground outline in the mission frame, height AGL.

    A point obstacle has a one-vertex outline; ``inflate_m`` is the keep-out margin around it.
    """

    outline_m: FloatArray  # (k, 2) x, y ENU; k = 1 for a point
    height_m: float
    inflate_m: float = 2.0


@dataclass(frozen=True)
class Camera:
    """The survey camera. Either the ground footprint is given directly, or the sensor.

    With a sensor, footprint width = sensor_width_mm * altitude / focal_length_mm and the
    ground sampling distance = footprint / image_width_px (QGroundControl's calculator).
    """

    footprint_width_m: float | None = None
    sensor_width_mm: float | None = None
    focal_length_mm: float | None = None
    image_width_px: int | None = None


@dataclass(frozen=True)
class SurveyTask:
    """Cover a ground field with the team's camera footprints (issue 5), in the mission frame.

    The planner turns it into F(t): a horizontal rectangle at ``altitude_m`` whose across-track
    width is n x footprint x (1 - side_overlap), moved along a boustrophedon path of lanes.
    """

    field_m: FloatArray  # (k, 2) field boundary, x, y ENU
    altitude_m: float  # above ground level (the mission origin's ground)
    footprint_width_m: float  # resolved from the camera at altitude
    side_overlap: float  # 0..1
    speed_m_s: float  # g0
    exclusions_m: tuple[FloatArray, ...] = ()  # (k, 2) polygons to skip
    obstacles: tuple[Obstacle, ...] = ()
    lane_heading_deg: float | None = None  # compass heading of the lanes; None = auto
    headland_m: float = 0.0  # turn margin inside the field boundary
    max_accel_m_s2: float = 0.5
    camera: Camera = field(default_factory=Camera)
    gsd_cm_px: float | None = None  # ground sampling distance, when the sensor is known
    ceiling_m: float = 120.0  # legal altitude ceiling AGL


Task = BarrierTask | SweepTask | PathTask | SurveyTask


@dataclass(frozen=True)
class FailureEvent:
    """A simulated vehicle failure: vehicle index (0-based) stops at mission time ``at_s``."""

    vehicle_index: int
    at_s: float
    kind: Literal["kill"] = "kill"


@dataclass(frozen=True)
class LinkFaultRule:
    """Faults the built-in simulator puts on the link of vehicle ``sys_id`` (None: every
    vehicle), direction ``up`` (to the vehicle), ``down`` or ``both``: Bernoulli ``loss`` or
    bursty loss ``gemodel`` = (p, r, loss_bad, loss_good) as netem's, ``duplicate`` and
    ``reorder`` shares, ``delay_s`` +- ``jitter_s``, and ``blackholes_s`` windows (mission s)
    in which every packet is lost."""

    sys_id: int | None = None
    direction: Literal["up", "down", "both"] = "both"
    loss: float = 0.0
    gemodel: tuple[float, float, float, float] | None = None
    duplicate: float = 0.0
    reorder: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    blackholes_s: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class Mission:
    """A validated mission, ready for `check`, `simulate` and `fly`."""

    name: str
    source: str  # file path the mission came from, for messages
    frame: Literal["local", "geodetic"]
    vehicles: VehicleTeam
    control: ControlConfig
    task: Task
    duration_s: float
    seed: int = 0
    origin: Origin | None = None
    end_action: EndAction = "land"
    failures: tuple[FailureEvent, ...] = ()
    #: the built-in simulator's link faults (the mission's ``world: links:``)
    links: tuple[LinkFaultRule, ...] = ()
    connections: tuple[str, ...] = ()  # MAVLink URLs for `fly`; empty = built-in simulator
