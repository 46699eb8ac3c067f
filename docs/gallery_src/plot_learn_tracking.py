"""
Learning the paper's tracking problem by experiment
===================================================

The paper's law (9) on the two-link arm with PD pre-feedback: each update takes a nominal trial
and a time-reversed probe trial, and the gradient they measure needs no model. A 10 ms grid
and 40 periods of the repetitive scheme keep this example short (the paper's 1 ms and 200
periods: ``philc reproduce tracking``).
"""

import matplotlib.pyplot as plt

import philc
from philc.experiments import tracking_reference

arm = philc.TwoLinkArm()
grid = philc.TimeGrid(L=4.0, dt=1e-2)
cost = philc.Cost(philc.Tracking(tracking_reference(grid.t)))
plant = philc.SimulatedPlant(arm.closed_loop(), grid)
law = philc.VariationalSymmetryLaw(cost, grid, gain=120.0, eps=1.0)
history = philc.run_repetitive(plant, law, cost, periods=40, b=0.05)

costs = history.nominal_costs
print(f"cost {costs[0]:.3g} -> {costs[-1]:.3g} in {len(history)} periods")

fig, ax = plt.subplots(figsize=(6, 3.5))
history.plot(title="law (9), repetitive scheme", ax=ax)
fig.tight_layout()
