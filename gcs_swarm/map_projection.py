"""PX4's map projection: how a PX4 vehicle relates its local NED frame to latitude/longitude.

PX4 (``src/lib/geo/geo.cpp``, ``MapProjection``) projects geodetic latitude/longitude onto its
local x (north) / y (east) plane with the azimuthal equidistant projection of a sphere of radius
6 371 000 m about the EKF origin, and its local z is minus the altitude above the origin's. That
is not a WGS-84 tangent plane: east distances differ by about 0.3 % at mid latitudes (0.3 m per
100 m), more than the collision distance over a field. Both the coordinator (vehicle NED <->
mission frame) and the PX4 stand-in (its position telemetry) use this one definition.

Scalar maths (``math``) on purpose: the stand-in calls it per telemetry message.
"""

from __future__ import annotations

import math

#: PX4's CONSTANTS_RADIUS_OF_EARTH, m
EARTH_RADIUS_M = 6_371_000.0


class MapProjection:
    """PX4's projection about one reference point (lat, lon in degrees; x north, y east, m)."""

    __slots__ = ("_cos_ref", "_lat0", "_lon0", "_sin_ref", "ref_lat_deg", "ref_lon_deg")

    def __init__(self, ref_lat_deg: float, ref_lon_deg: float) -> None:
        self.ref_lat_deg = float(ref_lat_deg)
        self.ref_lon_deg = float(ref_lon_deg)
        self._lat0 = math.radians(self.ref_lat_deg)
        self._lon0 = math.radians(self.ref_lon_deg)
        self._sin_ref = math.sin(self._lat0)
        self._cos_ref = math.cos(self._lat0)

    def project(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(x north, y east) in m of a geodetic point (PX4's ``MapProjection::project``)."""
        lat = math.radians(lat_deg)
        d_lon = math.radians(lon_deg) - self._lon0
        sin_lat, cos_lat, cos_d_lon = math.sin(lat), math.cos(lat), math.cos(d_lon)
        arg = self._sin_ref * sin_lat + self._cos_ref * cos_lat * cos_d_lon
        c = math.acos(min(1.0, max(-1.0, arg)))
        k = c / math.sin(c) if c != 0.0 else 1.0
        x = k * (self._cos_ref * sin_lat - self._sin_ref * cos_lat * cos_d_lon)
        y = k * cos_lat * math.sin(d_lon)
        return x * EARTH_RADIUS_M, y * EARTH_RADIUS_M

    def reproject(self, x_m: float, y_m: float) -> tuple[float, float]:
        """(lat, lon) in degrees of a local point (PX4's ``MapProjection::reproject``)."""
        x, y = x_m / EARTH_RADIUS_M, y_m / EARTH_RADIUS_M
        c = math.hypot(x, y)
        if c == 0.0:
            return self.ref_lat_deg, self.ref_lon_deg
        sin_c, cos_c = math.sin(c), math.cos(c)
        lat = math.asin(cos_c * self._sin_ref + x * sin_c * self._cos_ref / c)
        lon = self._lon0 + math.atan2(y * sin_c, c * self._cos_ref * cos_c
                                      - x * self._sin_ref * sin_c)
        return math.degrees(lat), math.degrees(lon)


class LocalGeodetic:
    """A PX4 vehicle's local NED (m, about its EKF origin) <-> geodetic (deg, deg, m AMSL):
    x, y by `MapProjection`, z = origin altitude - altitude (as PX4's EKF reports it)."""

    __slots__ = ("origin_alt_m", "projection")

    def __init__(self, origin_lat_deg: float, origin_lon_deg: float, origin_alt_m: float) -> None:
        self.projection = MapProjection(origin_lat_deg, origin_lon_deg)
        self.origin_alt_m = float(origin_alt_m)

    @property
    def origin_lat_deg(self) -> float:
        return self.projection.ref_lat_deg

    @property
    def origin_lon_deg(self) -> float:
        return self.projection.ref_lon_deg

    def geodetic_from_ned(self, n_m: float, e_m: float, d_m: float) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_m AMSL) of a local NED point."""
        lat, lon = self.projection.reproject(n_m, e_m)
        return lat, lon, self.origin_alt_m - d_m

    def ned_from_geodetic(self, lat_deg: float, lon_deg: float,
                          alt_m: float) -> tuple[float, float, float]:
        """Local NED (m) of a geodetic point."""
        n, e = self.projection.project(lat_deg, lon_deg)
        return n, e, self.origin_alt_m - alt_m


def origin_of(lat_deg: float, lon_deg: float, alt_m: float, ned_m: tuple[float, float, float],
              iterations: int = 4) -> tuple[float, float, float]:
    """The EKF origin (lat, lon, alt) of a vehicle whose point ``ned_m`` (local NED, m) is at
    the geodetic (lat, lon, alt): the projection inverted by fixed-point iteration (each step
    shrinks the error by about |ned| / R, so a few give machine precision within kilometres)."""
    n, e, d = (float(v) for v in ned_m)
    ref = MapProjection(lat_deg, lon_deg).reproject(-n, -e)  # the guess: home's own frame
    for _ in range(iterations):
        proj = MapProjection(*ref)
        pn, pe = proj.project(lat_deg, lon_deg)  # where the point lands from this guess
        ref = proj.reproject(pn - n, pe - e)  # move the origin by the miss
    return ref[0], ref[1], alt_m + d
