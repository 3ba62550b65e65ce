"""Control laws eq. 16, 17, 18 and 37."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs_swarm.coverage.control import (
    bounded_law,
    bounded_law_max_speed,
    clamp_speed,
    linear_law,
    repulsion,
    repulsive_law,
    scatter_add,
)

K = np.array([2.5, 0.5, 0.5])
vec3 = arrays(np.float64, (5, 3), elements=st.floats(-1e3, 1e3))


def test_linear_law_is_diagonal_gain_times_error():
    c = np.array([[1.0, 2.0, 3.0]])
    p = np.array([[0.0, 0.0, 1.0]])
    np.testing.assert_allclose(linear_law(c, p, [0.3, 0.3, 0.3]), [[0.3, 0.6, 0.6]])


def test_eq18_bound_is_the_paper_value():
    assert abs(bounded_law_max_speed(K) - 2.598) < 1e-3


@given(vec3, vec3, st.floats(0.01, 50))
@settings(max_examples=200, deadline=None)
def test_bounded_law_respects_eq18(c, p, gamma):
    u = bounded_law(c, p, K, gamma)
    assert np.all(np.linalg.norm(u, axis=1) <= bounded_law_max_speed(K) + 1e-12)
    # points towards the centroid, axis by axis (tanh is odd)
    assert np.all(np.sign(u) * np.sign(c - p) >= 0)


def test_bounded_law_saturates_far_from_centroid():
    u = bounded_law([[100.0, 100.0, 100.0]], [[0.0, 0.0, 0.0]], K, 1.0)
    np.testing.assert_allclose(np.linalg.norm(u), bounded_law_max_speed(K), rtol=1e-9)


def test_repulsion_pushes_close_pairs_apart_only():
    pos = np.array([[0.0, 0, 0], [0.3, 0, 0], [5.0, 0, 0]])
    r = repulsion(pos, [1.0, 1.0, 1.0], 1.0, 0.5)
    expected = np.tanh(0.5**2 - 0.3**2)
    np.testing.assert_allclose(r[0], [-expected, 0, 0], rtol=1e-12)
    np.testing.assert_allclose(r[1], [expected, 0, 0], rtol=1e-12)
    np.testing.assert_array_equal(r[2], 0.0)


def test_repulsion_respects_comm_range_and_coincidence():
    pos = np.array([[0.0, 0, 0], [0.3, 0, 0], [0.3, 0, 0]])
    r = repulsion(pos, [1.0, 1.0, 1.0], 1.0, 0.5, comm_range_m=0.2)
    np.testing.assert_array_equal(r, 0.0)  # out of range; coincident pair has no direction
    assert np.all(np.isfinite(repulsion(pos, [1, 1, 1], 1.0, 0.5)))


def test_repulsive_law_is_bounded_law_plus_repulsion():
    pos = np.array([[0.0, 0, 0], [0.2, 0.1, 0]])
    c = np.array([[1.0, 1, 1], [-1.0, 2, 0]])
    u = repulsive_law(c, pos, K, 2.0, [1.0, 1.0, 1.0], 0.5)
    np.testing.assert_allclose(u, bounded_law(c, pos, K, 2.0) + repulsion(pos, [1, 1, 1], 2.0, 0.5))


def test_clamp_speed_keeps_direction():
    v = np.array([[3.0, 4.0, 0.0], [0.1, 0.0, 0.0]])
    out = clamp_speed(v, 2.5)
    np.testing.assert_allclose(out[0], [1.5, 2.0, 0.0])
    np.testing.assert_allclose(out[1], v[1])


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 60), st.integers(0, 400), st.integers(0, 2**32 - 1))
def test_scatter_add_has_the_bits_of_numpy_add_at(n, k, seed) -> None:
    """The repulsion and the separation guard sum their pair terms per vehicle with it: the
    same sums, in the same order, as the np.add.at they replaced."""
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, n, k)
    values = rng.normal(0.0, 10.0 ** rng.uniform(-3, 3), (k, 3))
    values[rng.random((k, 3)) < 0.1] = -0.0
    want = np.zeros((n, 3))
    np.add.at(want, rows, values)
    got = scatter_add(n, rows, values)
    assert np.array_equal(got, want) and not np.signbit(got[got == 0.0]).any()


@settings(max_examples=100, deadline=None)
@given(st.integers(2, 80), st.integers(0, 2**32 - 1))
def test_repulsion_has_the_bits_of_the_add_at_sum(n, seed) -> None:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, 0.2 * n, (n, 3))
    got = repulsion(pos, K, 2.0, 1.5)
    from scipy.spatial import cKDTree

    want = np.zeros_like(pos)  # the former pair_push
    pairs = cKDTree(pos).query_pairs(1.5, output_type="ndarray")
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        diff = pos[i] - pos[j]
        dist = np.linalg.norm(diff, axis=1)
        ok = dist > 0.0
        i, j, diff, dist = i[ok], j[ok], diff[ok], dist[ok]
        mag = np.tanh(2.0 * np.maximum(0.0, 1.5**2 - dist**2))
        push = (mag / dist)[:, None] * diff * K
        np.add.at(want, i, push)
        np.add.at(want, j, -push)
    assert np.array_equal(got, want)
