"""L-BFGS and BB steps on experiment gradients (groundwork for the accelerated laws)."""

import numpy as np
import pytest

import philc
from philc.errors import InvalidArgumentError
from philc.experiments import tracking_problem
from philc.laws import LBFGSLaw

P = tracking_problem(variant="rest-to-rest", dt=1e-2)


@pytest.mark.parametrize("method, bound", [("lbfgs", 1e-5), ("bb", 2e-5)])
@pytest.mark.parametrize("K0", [12.0, 120.0, 1200.0])
def test_accelerated_laws_need_no_stability_bound(method, bound, K0):
    """Reset-based ILC, 100 trials: accepted costs never increase, for K0 over two orders of
    magnitude (measured: L-BFGS 2.2e-6 to 2.5e-6, BB 7.1e-6 to 9.7e-6; the paper's law with
    K = 120 reaches 9.4e-5 in the same 100 trials)."""
    law = LBFGSLaw(P.cost, P.grid, K0, eps=1.0, method=method)
    h = philc.run_ilc(P.plant(), law, P.cost, 100)
    assert h.monotone and h.final_cost <= bound
    assert h.kinds.count("rejected") == h.final_state["rejected"]
    assert len(h) == 100  # rejected candidates are periods too


def test_lbfgs_beats_the_plain_law_at_equal_trials():
    paper = philc.run_ilc(P.plant(), P.law(), P.cost, 100).final_cost
    law = LBFGSLaw(P.cost, P.grid, 120.0)
    assert philc.run_ilc(P.plant(), law, P.cost, 100).final_cost * 10 <= paper


def test_lbfgs_arguments_are_checked():
    with pytest.raises(InvalidArgumentError, match="`method`"):
        LBFGSLaw(P.cost, P.grid, 1.0, method="newton")
    with pytest.raises(InvalidArgumentError, match="`gain` must be positive"):
        LBFGSLaw(P.cost, P.grid, 0.0)
    assert np.all(LBFGSLaw(P.cost, P.grid, 1.0).init(P.grid.zeros(2)).u == 0)
