"""
Learning to the noise floor
===========================

With 1 mrad of sensor noise, the recommended law (L-BFGS on measured gradients, no gain to
tune) learns until its measured cost is the noise floor ½Σσ²L, the cost a perfect input would
measure, and the noise-free cost of what it learned comes down to about the floor (below it
with more periods: docs/noise.md). philc estimates σ from the
waits of the repetitive scheme.
"""

import matplotlib.pyplot as plt
import numpy as np

import philc
from philc.config import RunSpec
from philc.engine.runner import run_spec
from philc.experiments.reproduce import paper_config_path

spec = RunSpec.from_toml(paper_config_path("tracking")).with_(
    {"law": {"kind": "lbfgs"}, "grid.dt": 1e-2, "scheduler.periods": 150}
)
spec = RunSpec.from_dict({**spec.to_dict(), "noise": {"std": 1e-3, "seed": 0}})
history = run_spec(spec, progress=False)
noise = history.noise
nominal = history.nominal
print(f"sigma estimated {np.round(noise.std, 6)}, floor {noise.floor:.3g}")
print(
    f"learned input: measured {history.learned.cost:.3g}, noise-free {history.learned.true_cost:.3g}"
)

fig, ax = plt.subplots(figsize=(6, 3.5))
ax.semilogy([r.index for r in nominal], [r.cost for r in nominal], "o", ms=3, label="measured")
ax.semilogy([r.index for r in nominal], [r.true_cost for r in nominal], label="noise-free")
ax.axhline(noise.floor, ls="--", color="C4", label="noise floor")
ax.set_xlabel("period i")
ax.set_ylabel("cost")
ax.legend()
fig.tight_layout()
assert isinstance(philc.__version__, str)
