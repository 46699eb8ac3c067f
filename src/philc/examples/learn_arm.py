"""Learn to track the paper's reference on the two-link arm, by experiment only (law (9))."""

import philc
from philc.experiments import tracking_reference

arm = philc.TwoLinkArm()  # b1..b3 of the paper, friction D, PD gains KP, KD (docs/paper.md)
grid = philc.TimeGrid(L=4.0, dt=1e-3)
cost = philc.Cost(philc.Tracking(tracking_reference(grid.t)))  # 1/2 ||y - y_d||^2
plant = philc.SimulatedPlant(arm.closed_loop(), grid)  # the law sees only u -> y
law = philc.VariationalSymmetryLaw(cost, grid, gain=120.0, eps=1.0)
history = philc.run_repetitive(plant, law, cost, periods=200, b=0.05)

c = history.nominal_costs
print(f"cost {c[0]:.3g} -> {c[-1]:.3g}, monotone: {history.monotone}")
print("last waits dt(i):", history.delta_t[-4:])
