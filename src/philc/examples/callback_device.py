"""Drive your own device through the paper's repetitive scheme with `philc.CallbackPlant`.

The "device" here is a stand-in: a simulated two-link arm behind two callbacks, with a
two-sample input delay and 1e-3 rad encoder noise, as a real rig would have. Replace
`apply_period` and `wait_for_rest` with the calls to your hardware.

    .venv/bin/python examples/callback_device.py
"""

import numpy as np

import philc
from philc.experiments import tracking_reference

grid = philc.TimeGrid(L=4.0, dt=1e-3)
_device = philc.SimulatedPlant(philc.TwoLinkArm().closed_loop(), grid)  # the stand-in
_noise = np.random.default_rng(0)


def apply_period(u: np.ndarray):
    """Apply u (N + 1, 2) for one period; return the measured angles (and the state)."""
    delayed = np.vstack([np.repeat(u[:1], 2, axis=0), u[:-2]])  # 2 ms actuator delay
    trial = _device.run(delayed)
    return trial.y + 1e-3 * _noise.standard_normal(trial.y.shape), trial.x


def wait_for_rest(b: float, max_wait: float):
    """Hold u = 0 until |x| <= b (or max_wait s); return (waiting time, reached, state)."""
    rest = _device.rest(b, max_wait)
    return rest.delta_t, rest.reached, rest.x


plant = philc.CallbackPlant(grid, 2, apply_period, wait_for_rest, reset=_device.reset)
cost = philc.Cost(philc.Tracking(tracking_reference(grid.t)))
law = philc.VariationalSymmetryLaw(cost, grid, gain=120.0, eps=1.0, repeats=2)
history = philc.run_repetitive(plant, law, cost, periods=200, b=0.05)
c = history.nominal_costs
print(
    f"{len(history)} periods ({law.trials_per_update} per update): cost {c[0]:.3g} -> {c[-1]:.3g}"
)
