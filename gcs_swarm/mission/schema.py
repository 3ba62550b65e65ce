"""The mission file's structure and types, as strict pydantic v2 models.

These models check only what one key can say about itself (type, shape, sign, range).
Rules that relate keys to each other (condition 26, comm_range > sensing_range, polygon
validity, failure ids within the team) live in ``gcs_swarm.mission.rules``, which also turns
these models into the frozen domain objects. Key names are the ones users type; units are SI
(m, s, m/s, Hz) and degrees only for latitude/longitude.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    model_validator,
)
from pydantic_core import PydanticCustomError


def _vector_of(length: int, names: str | None = None) -> Callable[[object], object]:
    """A before-check that a list has exactly ``length`` entries (clearer than too_short)."""

    def check(value: object) -> object:
        if isinstance(value, list) and len(value) != length:
            ctx: dict[str, object] = {"expected": length, "actual": len(value)}
            if names is not None:
                ctx["names"] = names
            raise PydanticCustomError("vector_length", "wrong length", ctx)
        return value

    return check


# Physical bounds: a value beyond them is a typo (a unit, a missing decimal point), not a
# mission, and would otherwise pass `check` and then hang or crash a run.
MAX_COORDINATE_M = 100_000.0  # a mission frame's extent: PX4's local frame is a few km
MAX_DURATION_S = 86_400.0  # a day: far beyond any battery
MAX_SPEED_M_S = 50.0  # faster than any multicopter surveys (PX4's MPC_XY_VEL_MAX <= 20)
MAX_ACCEL_M_S2 = 100.0  # 10 g
MAX_GAIN = 1_000.0  # control gains, 1/s: beyond this the speed limit does all the work
MAX_ALT_AMSL_M = 9_000.0  # above Everest
MIN_ALT_AMSL_M = -500.0  # below the Dead Sea shore

#: coordinates, m (degrees in frame geodetic, bounded again there); strict: no bools or text
Number = Annotated[float, Field(ge=-MAX_COORDINATE_M, le=MAX_COORDINATE_M)]
Positive = Annotated[float, Field(gt=0, le=MAX_COORDINATE_M)]  # lengths, m (and the like)
Speed = Annotated[float, Field(gt=0, le=MAX_SPEED_M_S)]
Accel = Annotated[float, Field(gt=0, le=MAX_ACCEL_M_S2)]
Duration = Annotated[float, Field(gt=0, le=MAX_DURATION_S)]
Gain = Annotated[float, Field(gt=0, le=MAX_GAIN)]
Altitude = Annotated[float, Field(ge=MIN_ALT_AMSL_M, le=MAX_ALT_AMSL_M)]
Vec2 = Annotated[list[Number], BeforeValidator(_vector_of(2))]
Vec3 = Annotated[list[Number], BeforeValidator(_vector_of(3))]
GainVec3 = Annotated[list[Gain], BeforeValidator(_vector_of(3))]
NonNegative = Annotated[float, Field(ge=0, le=MAX_COORDINATE_M)]
# A ground point: [lat, lon] degrees in frame geodetic, [x, y] ENU metres in frame local.
GroundPoint = Annotated[list[Number], BeforeValidator(_vector_of(2, "[lat, lon] or [x, y]"))]


class StrictModel(BaseModel):
    """Base: no unknown keys, no type coercion, no NaN/inf, immutable."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _reject_unknown_keys(cls, data: object) -> object:
        # extra="forbid" reports the key but not what was allowed; we want "did you mean".
        if isinstance(data, dict):
            allowed = [f.alias or name for name, f in cls.model_fields.items()]
            for key in data:
                if key not in allowed:
                    raise PydanticCustomError(
                        "unknown_key", "unknown key", {"key": key, "allowed": allowed}
                    )
        return data


class OriginDoc(StrictModel):
    """``origin: {lat, lon, alt}``: WGS-84 degrees and metres AMSL."""

    lat: Annotated[float, Field(ge=-90, le=90)]
    lon: Annotated[float, Field(ge=-180, le=180)]
    alt: Altitude = 0.0


class RandomBoxDoc(StrictModel):
    """``random_box: {min, max, seed?}``: uniform start positions in an ENU box (m)."""

    min: Vec3
    max: Vec3
    seed: Annotated[int, Field(ge=0)] | None = None


class RandomPositionsDoc(StrictModel):
    random_box: RandomBoxDoc


def _list_or_mapping(mapping_tag: str) -> Callable[[object], str | None]:
    """A discriminator telling a YAML list ("list") from a mapping (``mapping_tag``)."""

    def form(value: object) -> str | None:
        if isinstance(value, list):
            return "list"
        return mapping_tag if isinstance(value, dict) else None

    return form


InitialPositions = Annotated[
    Annotated[list[Vec3], Tag("list")] | Annotated[RandomPositionsDoc, Tag("random")],
    Discriminator(
        _list_or_mapping("random"),
        custom_error_type="positions_form",
        custom_error_message=(
            "expected a list of [x, y, z] positions or {random_box: {min: [x, y, z], "
            "max: [x, y, z]}}"
        ),
    ),
]


MAX_VEHICLES = 100_000  # far beyond MAVLink's 255 system ids; stops a typo allocating GBs


class VehiclesDoc(StrictModel):
    count: Annotated[int, Field(ge=1, le=MAX_VEHICLES)]
    initial_positions: InitialPositions
    max_speed: Speed
    sensing_range: Positive
    comm_range: Positive
    footprint_width: Positive | None = None
    endurance: Duration | None = None  # s of flight per battery (survey estimate, warning only)


class RepulsionDoc(StrictModel):
    """Eq. 37's pairwise term: diagonal K_ij and the distance d_c (m)."""

    gains: GainVec3
    distance: Positive


class TrackingDoc(StrictModel):
    """Section 8.2's tracking law gains; defaults are the paper's SITL values."""

    l1: GainVec3 = [2.0, 2.5, 3.0]
    l2: GainVec3 = [2.5, 3.0, 4.0]
    lij: GainVec3 = [1.0, 1.0, 1.0]
    mu1: Gain = 2.0
    mu2: Gain = 1.5


def _heading(value: object) -> object:
    # One clear sentence instead of pydantic's two (number branch and 'auto' branch).
    if value == "auto":
        return value
    is_number = isinstance(value, int | float) and not isinstance(value, bool)
    if not is_number or not 0 <= value < 360:  # type: ignore[operator]
        raise PydanticCustomError("heading", "bad heading", {})
    return value


Heading = Annotated[float | Literal["auto"], BeforeValidator(_heading)]


class ControlDoc(StrictModel):
    law: Literal["linear", "bounded", "repulsive"]
    gains: GainVec3
    gamma: Gain = 1.0
    repulsion: RepulsionDoc | None = None
    rate_hz: Annotated[float, Field(ge=1, le=500)] = 20.0
    setpoint: Literal["velocity", "position", "attitude"] = "velocity"
    tracking: TrackingDoc | None = None
    heading: Heading = "auto"


class BarrierDoc(StrictModel):
    polygon: list[Vec3]


class BoxDoc(StrictModel):
    min: Vec3
    max: Vec3


class ExtrudeDoc(StrictModel):
    """A cross-section outline (u, v) extruded along the sweep axis from ``from`` to ``to``."""

    outline: list[Vec2]
    from_: Number = Field(alias="from")
    to: Number


class VolumePieceDoc(StrictModel):
    """One piece of the sweep volume: exactly one of ``box`` or ``extrude``."""

    box: BoxDoc | None = None
    extrude: ExtrudeDoc | None = None


class SweepDoc(StrictModel):
    volume: list[VolumePieceDoc]
    axis: Literal["x", "y", "z"]
    speed: Speed
    start: Number
    end: Number


class PathDoc(StrictModel):
    polygon: list[Vec3]
    waypoints: list[Vec3]
    speed: Speed
    max_accel: Accel = 1.0
    field: list[Vec3] | None = None


class BoundaryDoc(StrictModel):
    """A polygon as a mapping: inline ``polygon`` or ``file`` (GeoJSON, KML/KMZ, QGC .plan).

    ``name`` / ``role`` pick one feature of a GeoJSON file (properties.name / .role) or one
    placemark of a KML file (by name); the default is the file's first polygon.
    """

    polygon: list[GroundPoint] | None = None
    file: str | None = None
    name: str | None = None
    role: str | None = None


Boundary = Annotated[
    Annotated[list[GroundPoint], Tag("list")] | Annotated[BoundaryDoc, Tag("mapping")],
    Discriminator(
        _list_or_mapping("mapping"),
        custom_error_type="boundary_form",
        custom_error_message=(
            "expected a list of [lat, lon] (or [x, y]) vertices, {polygon: [...]} or "
            "{file: field.geojson|.kml|.kmz|.plan}"
        ),
    ),
]


class ObstacleDoc(StrictModel):
    """A point obstacle ``{at: [lat, lon], height}`` or a polygon ``{polygon: [...], height}``."""

    at: GroundPoint | None = None
    polygon: list[GroundPoint] | None = None
    height: Positive  # m above ground
    inflate: NonNegative = 2.0  # m keep-out margin around it


class CameraDoc(StrictModel):
    """``{footprint: m}`` or ``{sensor_width: mm, focal_length: mm, image_width: px}``."""

    # plausible cameras: a typo of units (metres for mm) is an error, not a 60 km footprint
    footprint: Annotated[float, Field(gt=0, le=1_000)] | None = None  # m
    sensor_width: Annotated[float, Field(ge=1, le=100)] | None = None  # mm
    focal_length: Annotated[float, Field(ge=1, le=2_000)] | None = None  # mm
    image_width: Annotated[int, Field(ge=100, le=100_000)] | None = None  # px





class SurveyDoc(StrictModel):
    """``task: survey``: a ground field covered by the team's camera footprints (issue 5)."""

    field: Boundary
    exclusions: list[Boundary] = []
    obstacles: list[ObstacleDoc] = []
    altitude: Positive | None = None  # m AGL; or derived from gsd
    gsd: Annotated[float, Field(gt=0, le=100)] | None = None  # cm/px target ground sampling
    ground_alt: Altitude | None = None  # m AMSL of the field (default origin altitude)
    camera: CameraDoc
    side_overlap: Annotated[float, Field(ge=0, le=0.9)] = 0.2
    heading: Heading = "auto"
    speed: Speed
    headland: NonNegative = 0.0
    max_accel: Accel = 0.5
    ceiling: Positive = 120.0  # m AGL legal ceiling


class TaskDoc(StrictModel):
    """Exactly one of ``barrier``, ``sweep``, ``path`` or ``survey`` (checked in rules)."""

    barrier: BarrierDoc | None = None
    sweep: SweepDoc | None = None
    path: PathDoc | None = None
    survey: SurveyDoc | None = None


class FailureDoc(StrictModel):
    """``{vehicle: <system id, 1-based>, kill_at: <mission time, s>}``."""

    vehicle: int
    kill_at: Annotated[float, Field(le=MAX_DURATION_S)]


Fraction = Annotated[float, Field(ge=0, le=1)]
LinkDelay = Annotated[float, Field(ge=0, le=60)]  # s: far beyond any radio's


class GilbertElliottDoc(StrictModel):
    """Bursty loss as netem's ``gemodel``: per packet, GOOD -> BAD with ``p``, BAD -> GOOD with
    ``r``; lost with ``loss_bad`` in BAD and ``loss_good`` in GOOD."""

    p: Fraction
    r: Fraction
    loss_bad: Fraction = 1.0
    loss_good: Fraction = 0.0


class LinkDoc(StrictModel):
    """Faults of the built-in simulator's link to one vehicle (or every vehicle), one or
    both directions (up: to the vehicle; down: from it)."""

    vehicle: int | None = None
    direction: Literal["up", "down", "both"] = "both"
    loss: Fraction = 0.0
    gemodel: GilbertElliottDoc | None = None
    duplicate: Fraction = 0.0
    reorder: Fraction = 0.0
    delay: LinkDelay = 0.0
    jitter: LinkDelay = 0.0
    blackholes: list[Vec2] = []  # [start, end] mission s


class WorldDoc(StrictModel):
    """What the built-in simulator's world holds that the coordinator does not read."""

    links: list[LinkDoc] = []


class MissionDoc(StrictModel):
    """The whole mission file."""

    name: str | None = None
    frame: Literal["local", "geodetic"] = "local"
    origin: OriginDoc | None = None
    seed: Annotated[int, Field(ge=0)] = 0
    duration: Duration
    vehicles: VehiclesDoc
    control: ControlDoc
    task: TaskDoc
    end_action: Literal["land", "rtl", "hold"] = "land"
    failures: list[FailureDoc] = []
    world: WorldDoc | None = None
    connections: list[str] = []
