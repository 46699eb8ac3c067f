import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import philc
from philc import Cost, InputEnergy, TimeSymmetry, Tracking, ViaPoints
from philc.errors import InvalidArgumentError

G = philc.TimeGrid(2.0, 0.01)


def _terms(rng):
    yd = rng.normal(size=(G.n_nodes, 2))
    F = philc.window(G, [0.0, 1.0, 2.0], 0.1) * 1.0
    return [
        Tracking(yd, 0.7),
        ViaPoints(yd, F, 3.0),
        ViaPoints(yd, rng.uniform(size=G.n_nodes), 2.0),
        TimeSymmetry(1.5),
        InputEnergy(0.3),
    ]


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_gradients_match_central_differences(seed):
    """d/ds Gamma(u + s du, y + s dy) = <Gamma_u, du> + <Gamma_y, dy>; the costs are quadratic, so
    the central difference is exact up to rounding (relative 1e-9)."""
    rng = np.random.default_rng(seed)
    u, y, du, dy = (rng.normal(size=(G.n_nodes, 2)) for _ in range(4))
    for term in _terms(rng):
        cost = Cost(term)
        h = 1e-3
        fd = (
            cost.value(G, u + h * du, y + h * dy).total
            - cost.value(G, u - h * du, y - h * dy).total
        ) / (2 * h)
        an = philc.inner(G, cost.grad_u(G, u, y), du) + philc.inner(G, cost.grad_y(G, u, y), dy)
        assert fd == pytest.approx(an, rel=1e-9, abs=1e-12), term.name


def test_values_on_known_signals():
    t = G.t[:, None]
    ones = np.ones((G.n_nodes, 1))
    assert Cost(Tracking(0 * ones)).value(G, ones, 2 * ones).total == pytest.approx(0.5 * 4 * 2.0)
    # y = t on [0, 2]: y - R y = 2t - 2; 1/2 int (2t-2)^2 = 4/3 (trapezoid exact to O(dt^2))
    assert Cost(TimeSymmetry(1.0)).value(G, ones, t).total == pytest.approx(4 / 3, rel=1e-4)
    assert Cost(InputEnergy(2.0)).value(G, 3 * ones, ones).total == pytest.approx(0.5 * 2 * 9 * 2.0)


def test_sum_and_parts(rng):
    terms = [Tracking(np.zeros((G.n_nodes, 2))), TimeSymmetry(1.0), InputEnergy(1.0)]
    cost = Cost(*terms)
    u, y = rng.normal(size=(2, G.n_nodes, 2))
    val = cost.value(G, u, y)
    assert set(val) == {"tracking", "time_symmetry", "input_energy"}
    assert val.total == pytest.approx(sum(val.values()), rel=1e-15)
    np.testing.assert_allclose(cost.grad_y(G, u, y), y + 2 * (y - y[::-1]))


def test_via_points_from_points():
    vp = ViaPoints.from_points(G, [0.0, 1.0, 2.0], [[0, 0], [1, 1], [0, 0]], 0.1, 100.0)
    assert vp.window.sum() == 11 + 21 + 11 - 0  # nodes within +-0.1 s, clipped at the ends
    np.testing.assert_array_equal(vp.reference[100], [1.0, 1.0])
    np.testing.assert_array_equal(vp.reference[0], [0.0, 0.0])


def test_cost_errors_name_the_argument():
    with pytest.raises(InvalidArgumentError, match="at least one term"):
        Cost()
    with pytest.raises(InvalidArgumentError, match="distinct"):
        Cost(TimeSymmetry(1.0), TimeSymmetry(2.0))
    with pytest.raises(InvalidArgumentError, match="`weight` must be non-negative"):
        TimeSymmetry(-1.0)
    with pytest.raises(InvalidArgumentError, match="`reference` has shape"):
        Cost(Tracking(np.zeros((G.n_nodes, 2)))).value(
            G, np.zeros((G.n_nodes, 1)), np.zeros((G.n_nodes, 1))
        )
    with pytest.raises(InvalidArgumentError, match="`values` must have one row per via-point"):
        ViaPoints.from_points(G, [0.0, 1.0], [[0, 0]], 0.1)
    with pytest.raises(InvalidArgumentError, match="`y` must be finite"):
        Cost(TimeSymmetry()).value(G, np.zeros((G.n_nodes, 1)), np.full((G.n_nodes, 1), np.nan))


def test_tail_cost_gradients_match_central_differences(rng):
    """The extended cost of the observation tail: restricted period terms plus the tail term."""
    from philc.tail import ObservationTail, extend

    yd = rng.normal(size=(G.n_nodes, 2))
    base = Cost(Tracking(yd, 0.7), TimeSymmetry(1.5), InputEnergy(0.3))
    ext, cost, support = extend(base, G, ObservationTail(1.0, 2.0))
    assert support == G.n_nodes and ext.n_nodes == G.n_nodes + 100
    u, y, du, dy = (rng.normal(size=(ext.n_nodes, 2)) for _ in range(4))
    h = 1e-3
    fd = (
        cost.value(ext, u + h * du, y + h * dy).total
        - cost.value(ext, u - h * du, y - h * dy).total
    ) / (2 * h)
    an = philc.inner(ext, cost.grad_u(ext, u, y), du) + philc.inner(ext, cost.grad_y(ext, u, y), dy)
    assert fd == pytest.approx(an, rel=1e-9)
    # on [0, L] the restricted terms equal the period's own cost
    period = base.value(G, u[: G.n_nodes], y[: G.n_nodes])
    assert cost.value(ext, u, y).total - cost.value(ext, u, y)["tail"] == pytest.approx(
        period.total, rel=1e-12
    )


def test_submodules_named_in_the_readme_resolve():
    for name in (
        "tail",
        "store",
        "config",
        "engine",
        "laws",
        "plotting",
        "optimum",
        "linearize",
        "experiments",
    ):
        assert getattr(philc, name).__name__ == f"philc.{name}"
