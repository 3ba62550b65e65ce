"""Safety layer: speed clamp, geofence, minimum separation — closed-loop where it matters."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_swarm.safety import (
    BoxFence,
    CylinderFence,
    SafetyLayer,
    separation_guard,
    stoppable_speed_m_s,
)


def test_head_on_vehicles_never_get_closer_than_the_stop_distance() -> None:
    pos = np.array([[0.0, 0.0, 2.0], [4.0, 0.1, 2.0]])
    target_vel = np.array([[2.0, 0.0, 0.0], [-2.0, 0.0, 0.0]])  # straight at each other
    layer = SafetyLayer(max_speed_m_s=3.5, stop_distance_m=0.5)
    dt, min_d = 0.02, np.inf
    for _ in range(500):
        vel, _ = layer.apply(pos, target_vel)
        pos = pos + vel * dt
        min_d = min(min_d, float(np.linalg.norm(pos[0] - pos[1])))
    assert min_d >= 0.5 - 0.02
    assert min_d < 1.0  # they do close in
    assert pos[0, 0] > pos[1, 0] + 10.0  # and get past each other


def test_moving_apart_is_not_limited_and_approach_is_cut_to_a_stoppable_speed() -> None:
    pos = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    apart = np.array([[-1.0, 0.3, 0.0], [1.0, 0.0, 0.0]])
    out, limited = separation_guard(pos, apart, 0.5, 5.0)
    assert np.array_equal(out, apart) and limited.size == 0
    towards = np.array([[1.0, 0.3, 0.0], [0.0, 0.0, 0.0]])
    out, limited = separation_guard(pos, towards, 0.5, 5.0)
    # 0.5 m to the stop distance: v 0.3 s + v^2 / 4 = 0.5 -> v = 0.936 m/s, half each
    assert stoppable_speed_m_s(0.5) == pytest.approx(0.9362, abs=1e-4)
    assert out[0] == pytest.approx([0.4681, 0.3, 0.0], abs=1e-4)  # the sideways part stays
    assert list(limited) == [0]
    slow = np.array([[0.2, 0.0, 0.0], [0.0, 0.0, 0.0]])  # already slow enough: untouched
    out, limited = separation_guard(pos, slow, 0.5, 5.0)
    assert np.array_equal(out, slow) and limited.size == 0


@pytest.mark.parametrize("lag_s", [0.1, 0.25])
def test_lagging_vehicles_converging_at_full_speed_stay_outside_the_stop_distance(lag_s) -> None:
    """What a fixed slow-down band misses: autopilots follow a velocity setpoint with a lag
    and bounded acceleration, so a vehicle crossing towards a neighbour at u_max coasts on.
    Vehicles here are first-order (time constant ``lag_s``, |a| <= 3 m/s^2) and see
    commands one 20 Hz tick late."""
    layer = SafetyLayer(max_speed_m_s=3.5, stop_distance_m=0.75)
    pos = np.array([[0.0, 0.0, 6.0], [6.0, 0.3, 6.0], [3.0, -5.0, 6.0]])
    vel = np.zeros((3, 3))
    # every vehicle wants the same point at full speed, as towards centroids in a sliver
    goal = np.array([3.0, 0.0, 6.0])
    dt, tick, pending, min_d = 0.01, 0.05, np.zeros((3, 3)), np.inf
    for step in range(1500):
        if step % round(tick / dt) == 0:
            want = goal - pos
            want *= 3.5 / np.maximum(np.linalg.norm(want, axis=1, keepdims=True), 1e-9)
            cmd, _ = layer.apply(pos, pending)
            pending = want  # seen by the vehicles one tick later
            applied = cmd
        acc = np.clip((applied - vel) / lag_s, -3.0, 3.0)
        vel = vel + acc * dt
        pos = pos + vel * dt
        d = np.linalg.norm(pos[:, None] - pos[None], axis=2) + np.eye(3) * 1e9
        min_d = min(min_d, float(d.min()))
    assert min_d >= 0.5  # d_c = stop distance / 1.5, as the control loop sets it
    assert min_d < 1.5  # they did close in


def test_box_fence_brakes_at_the_wall_and_pushes_back_from_outside() -> None:
    fence = BoxFence(np.array([0.0, 0.0, 0.0]), np.array([10.0, 10.0, 5.0]))
    layer = SafetyLayer(max_speed_m_s=3.0, fence=fence)
    pos = np.array([[8.0, 5.0, 2.0]])
    for _ in range(1000):
        vel, _ = layer.apply(pos, [[3.0, 0.0, 0.0]])
        pos = pos + vel * 0.02
    assert pos[0, 0] <= 10.0 and pos[0, 0] > 9.9
    vel, report = layer.apply([[12.0, 5.0, 6.0]], [[1.0, 0.0, 0.0]])
    assert vel[0, 0] < 0.0 and vel[0, 2] < 0.0 and list(report.fenced) == [0]
    assert fence.clamp_position(np.array([12.0, -1.0, 2.0])) == pytest.approx([10.0, 0.0, 2.0])


def test_cylinder_fence_limits_only_the_outward_radial_component() -> None:
    fence = CylinderFence(np.array([0.0, 0.0]), 10.0, 0.0, 20.0)
    vel = fence.limit_velocity(np.array([[9.5, 0.0, 5.0]]), np.array([[2.0, 1.0, 0.0]]), 1.0)
    assert vel[0] == pytest.approx([0.5, 1.0, 0.0])  # tangential untouched
    inward = fence.limit_velocity(np.array([[9.5, 0.0, 5.0]]), np.array([[-2.0, 0.0, 0.0]]), 1.0)
    assert inward[0] == pytest.approx([-2.0, 0.0, 0.0])
    assert fence.contains(fence.clamp_position(np.array([[30.0, 40.0, 25.0]])))[0]


def test_every_command_is_clamped_to_u_max() -> None:
    rng = np.random.default_rng(3)
    layer = SafetyLayer(max_speed_m_s=3.5, fence=BoxFence(np.zeros(3), np.full(3, 50.0)))
    pos = rng.uniform(-10, 60, size=(200, 3))
    vel, report = layer.apply(pos, rng.normal(0, 10, size=(200, 3)))
    assert np.linalg.norm(vel, axis=1).max() <= 3.5 + 1e-9
    assert report.speed_clamped.size > 100


def _guard_every_pair(pos: np.ndarray, vel: np.ndarray, stop_m: float,
                      guard_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The separation guard written out over every pair closer than the guard distance (the
    rule in `separation_guard`'s docstring, without its shortcuts)."""
    out = vel.copy()
    limited = set()
    for a in range(len(pos)):
        for b in range(a + 1, len(pos)):
            diff = pos[b] - pos[a]
            d = float(np.linalg.norm(diff))
            if d > guard_m or d == 0.0:
                continue
            u = diff / d
            allowed = 0.5 * float(stoppable_speed_m_s(d - stop_m))
            for k, direction in ((a, u), (b, -u)):
                excess = max(float(vel[k] @ direction) - allowed, 0.0)
                if excess > 0.0:
                    out[k] -= excess * direction
                    limited.add(k)
    return out, np.array(sorted(limited), dtype=np.int64)


@pytest.mark.parametrize("seed", range(40))
def test_separation_guard_equals_the_rule_applied_to_every_pair(seed: int) -> None:
    """Swarms from sparse to crowded, slow to fast (the guard's shortcuts: looking only as far
    as the fastest command can matter, returning early when nothing is limited, must not
    change what it does)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 60))
    side_m = float(rng.choice([2.0, 8.0, 30.0]))
    pos = rng.uniform(0.0, side_m, (n, 3))
    if seed % 5 == 0:
        pos[1] = pos[0]  # coincident vehicles
    speed_m_s = float(rng.choice([0.05, 0.5, 3.0]))
    vel = rng.normal(0.0, speed_m_s, (n, 3))
    stop_m, guard_m = 0.75, 3.9
    got, limited = separation_guard(pos, vel, stop_m, guard_m)
    want, want_limited = _guard_every_pair(pos, vel, stop_m, guard_m)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)  # summation order only
    assert list(limited) == list(want_limited)


def test_separation_guard_has_the_bits_of_the_add_at_version() -> None:
    """The guard sums each vehicle's cuts with `scatter_add`: on swarms closing in on each
    other, the same limited velocities, bit for bit, as the np.add.at sum it replaced."""
    from scipy.spatial import cKDTree

    from gcs_swarm.safety import BRAKE_ACCEL_M_S2, REACT_S

    rng = np.random.default_rng(3)
    for n in (2, 5, 40, 250):
        pos = rng.uniform(0.0, 0.6 * np.sqrt(n) + 1.0, (n, 3))
        vel = rng.normal(0.0, 1.5, (n, 3))
        got, limited = separation_guard(pos, vel, 0.5, 4.0)
        want = vel.copy()  # the former sum, over every pair within the guard distance
        pairs = cKDTree(pos).query_pairs(4.0, output_type="ndarray")
        i, j = pairs[:, 0], pairs[:, 1]
        diff = pos[j] - pos[i]
        d = np.linalg.norm(diff, axis=1)
        u = diff / d[:, None]
        allowed = 0.5 * stoppable_speed_m_s(d - 0.5, BRAKE_ACCEL_M_S2, REACT_S)
        delta = np.zeros_like(vel)
        cut = []
        for k, direction in ((i, u), (j, -u)):
            excess = np.maximum(np.einsum("ij,ij->i", vel[k], direction) - allowed, 0.0)
            np.add.at(delta, k, -excess[:, None] * direction)
            cut.append(k[excess > 0.0])
        want = vel + delta
        assert len(limited) > 0 or n < 40  # the dense swarms do close in
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(limited, np.unique(np.concatenate(cut)))


def test_in_a_crowd_every_pair_limit_holds_at_once_and_nobody_is_sped_up() -> None:
    """Summed per-pair cuts can carry a vehicle towards a third neighbour (or add up past what
    each asked): the layer's output meets every pair's limit together."""
    from gcs_swarm.safety import BRAKE_ACCEL_M_S2, REACT_S

    rng = np.random.default_rng(11)
    layer = SafetyLayer(max_speed_m_s=2.6, stop_distance_m=0.75)
    pos = rng.uniform(0.0, [4.0, 4.0, 2.0], (300, 3))  # paper case 2's start box, 300 vehicles
    cmd = rng.normal(0.0, 1.0, (300, 3))
    cmd *= np.minimum(1.0, 2.6 / np.linalg.norm(cmd, axis=1))[:, None]
    out, report = layer.apply(pos, cmd)
    assert report.separation_limited.size > 0
    diff = pos[None] - pos[:, None]  # [i, j]: from i towards j
    d = np.linalg.norm(diff, axis=2)
    np.fill_diagonal(d, np.inf)
    approach = np.einsum("ik,ijk->ij", out, diff) / d
    allowed = 0.5 * stoppable_speed_m_s(d - 0.75, BRAKE_ACCEL_M_S2, REACT_S)
    near = d < layer.guard_distance_m
    assert (approach[near] <= allowed[near] + 1e-12).all()  # float round-off of the products
    assert (np.linalg.norm(out, axis=1) <= np.linalg.norm(cmd, axis=1) + 1e-12).all()


def test_a_vehicle_lagging_its_target_slides_round_a_keep_out_instead_of_crossing_it() -> None:
    """A survey's keep-out (here a 2 m disc, as an inflated tree) between a vehicle and the
    point it is driven to: the layer brakes the approach to the keep-out's edge (gain x
    distance) and the vehicle passes round it; one inside is pushed straight out."""
    from shapely.geometry import Point, box

    from gcs_swarm.safety import KeepOutFence

    tree = Point(10.0, 0.2).buffer(2.0)
    layer = SafetyLayer(max_speed_m_s=3.0, keep_out=KeepOutFence(tree), stop_distance_m=None)
    pos = np.array([[0.0, 0.0, 6.0]])
    goal = np.array([20.0, 0.0, 6.0])
    dt, closest = 0.05, np.inf
    for _ in range(600):
        u = 1.0 * (goal - pos)  # the linear law, straight through the tree
        vel, _ = layer.apply(pos, u)
        pos = pos + vel * dt
        closest = min(closest, float(Point(pos[0, :2]).distance(Point(10.0, 0.2))))
    assert closest >= 2.0 - 1e-6  # never over the keep-out
    assert np.linalg.norm(pos[0] - goal) < 0.5  # and it gets past it
    shed = SafetyLayer(max_speed_m_s=3.0, keep_out=KeepOutFence(box(8.0, -2.0, 12.0, 2.0)),
                       stop_distance_m=None)
    inside = np.array([[11.5, 0.5, 6.0]])  # 0.5 m inside its east wall
    vel, report = shed.apply(inside, np.zeros((1, 3)))
    assert vel[0] == pytest.approx([0.5, 0.0, 0.0], abs=1e-12)  # out east at gain x depth
    assert list(report.fenced) == [0]
