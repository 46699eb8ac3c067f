"""
The gradient measured by the plant itself
=========================================

Variational symmetry (Theorem 1): the adjoint of the linearised input-output map is produced
by running the plant with a time-reversed input, (dΣ(u))* w ≈ R(Σ(u + εRw) − Σ(u))/ε. Here
the experiment adjoint of the two-link arm is compared with the model-based adjoint (a
backward sweep of the linearisation): along a time-symmetric trajectory they agree to first
order in ε.
"""

import matplotlib.pyplot as plt
import numpy as np

import philc

arm = philc.TwoLinkArm()
system = arm.closed_loop()
grid = philc.TimeGrid(L=2.0, dt=2e-3)
t = grid.t[:, None]
u = 2.0 * np.sin(np.pi * t / grid.L) ** 2 * np.array([1.0, 0.5])  # time-symmetric input
w = np.cos(2 * np.pi * t / grid.L) * np.array([0.3, -0.2])
x0 = np.zeros(4)


def run(v):
    return philc.simulate(system, grid, v, x0).y


measured = philc.experiment_adjoint(run, u, w, eps=1e-3)
model = philc.model_adjoint(system, grid, x0, u, w)
rel = philc.norm(grid, measured - model) / philc.norm(grid, model)
print(f"relative difference of the two adjoints: {rel:.2e}")

fig, axes = plt.subplots(1, 2, figsize=(8, 3), sharex=True)
for c, ax in enumerate(axes):
    ax.plot(grid.t, model[:, c], label="model adjoint")
    ax.plot(grid.t, measured[:, c], "--", label="by experiment")
    ax.set_title(f"joint {c + 1}")
    ax.set_xlabel("t [s]")
axes[0].legend()
fig.tight_layout()
