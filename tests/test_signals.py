import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from philc import TimeGrid, inner, norm, reverse, window
from philc.errors import InvalidArgumentError


def test_grid_nodes_and_weights():
    g = TimeGrid(4.0, 1e-3)
    assert g.n_steps == 4000 and g.n_nodes == 4001
    assert g.t[0] == 0.0 and g.t[-1] == 4.0
    assert g.weights.sum() == pytest.approx(4.0, rel=1e-14)


@pytest.mark.parametrize(
    "L, dt, match",
    [
        (0.0, 1e-3, "`L` must be positive"),
        (-1.0, 1e-3, "`L` must be positive"),
        (4.0, 0.0, "`dt` must be positive"),
        (4.0, -1e-3, "`dt` must be positive"),
        (4.0, 0.3, "`dt` must divide `L`"),
        (float("nan"), 0.1, "`L` must be finite"),
        ("4", 0.1, "`L` must be a real number"),
    ],
)
def test_grid_rejects_bad_arguments(L, dt, match):
    with pytest.raises(InvalidArgumentError, match=match):
        TimeGrid(L, dt)


def test_inner_is_exact_for_piecewise_linear_products():
    g = TimeGrid(2.0, 0.01)
    ones = np.ones((g.n_nodes, 1))
    assert inner(g, ones, g.t[:, None]) == pytest.approx(2.0, rel=1e-14)  # int t = L^2/2
    assert norm(g, ones) == pytest.approx(np.sqrt(2.0), rel=1e-14)


def test_inner_rejects_mismatched_shapes():
    g = TimeGrid(1.0, 0.1)
    with pytest.raises(InvalidArgumentError, match="one shape"):
        inner(g, np.zeros((11, 2)), np.zeros((11, 1)))


signals = st.integers(2, 40).flatmap(
    lambda n: st.tuples(
        st.just(n),
        arrays(np.float64, (n + 1, 2), elements=st.floats(-1e3, 1e3)),
        arrays(np.float64, (n + 1, 2), elements=st.floats(-1e3, 1e3)),
    )
)


@settings(max_examples=60, deadline=None)
@given(signals)
def test_reversal_is_an_involution_and_self_adjoint(data):
    n, a, b = data
    g = TimeGrid(1.0, 1.0 / n)
    np.testing.assert_array_equal(reverse(reverse(a)), a)
    lhs, rhs = inner(g, reverse(a), b), inner(g, a, reverse(b))
    # Same products summed in another order: equal to rounding of the largest term.
    scale = g.dt * (np.abs(a) * np.abs(b[::-1])).sum() + 1e-300
    assert abs(lhs - rhs) <= 1e-13 * scale


def test_window_includes_edges_and_clips():
    g = TimeGrid(4.0, 0.05)
    F = window(g, [0.0, 2.0, 4.0], 0.1)
    inside = g.t[F == 1.0]
    np.testing.assert_allclose(inside, [0.0, 0.05, 0.1, 1.9, 1.95, 2.0, 2.05, 2.1, 3.9, 3.95, 4.0])


@pytest.mark.parametrize(
    "times, hw, match",
    [([5.0], 0.1, "must lie in"), ([], 0.1, "at least one"), ([1.0], 0.0, "half_width")],
)
def test_window_rejects_bad_arguments(times, hw, match):
    with pytest.raises(InvalidArgumentError, match=match):
        window(TimeGrid(4.0, 0.1), times, hw)


def test_grid_check_names_argument():
    g = TimeGrid(1.0, 0.1)
    with pytest.raises(
        InvalidArgumentError, match=r"`u` must be a signal of shape .*\(11, 2\).*\(11, 3\)"
    ):
        g.check("u", np.zeros((11, 3)), 2)
    bad = np.zeros((11, 2))
    bad[3, 1] = np.inf
    with pytest.raises(InvalidArgumentError, match="`u` must be finite.*index \\(3, 1\\)"):
        g.check("u", bad, 2)
