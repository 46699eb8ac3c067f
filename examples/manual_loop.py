"""Run the experiments by hand, one period at a time, and keep the history between sessions.

Each call of this script does ONE period: it asks the law for the next input, "applies" it
(here: a simulated arm; on a rig you would play the input file and record the output), and
appends the measured trial to a run directory. The next call rebuilds the law from the stored
trials (`philc.experiments.runner.replay`), so the learning state survives restarts.

    .venv/bin/python examples/manual_loop.py runs/by-hand    # repeat as often as you like
"""

import sys
from pathlib import Path

import philc
from philc.config import build, resolve
from philc.experiments.runner import replay
from philc.plants import Trial
from philc.store import RunStore

out = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/by-hand")
store = RunStore(out)
if not store.exists():
    cfg = resolve({"name": "by-hand", "grid": {"dt": 0.01}, "cost": {"tracking": {}}})
    store.create(cfg, planned_periods=cfg["scheduler"]["periods"], version=philc.__version__)
cfg = store.read_config()
setup = build(cfg)
history = store.load_history(setup.grid)

law = setup.law()
replay(law, history)  # the law is now where it was after the stored periods
request = law.next_input()

# --- the experiment: on a rig, apply request.u for one period and measure y --------------
rig = setup.plant()
if history.records:
    last = history.records[-1]
    rig.restore(last.x_after, last.t0 + setup.grid.L + last.delta_t)
t0 = rig.time
measured = rig.run(request.u)
rest = rig.rest(cfg["scheduler"]["b"], cfg["scheduler"]["max_wait"])
# ------------------------------------------------------------------------------------------

law.observe(Trial(t0, setup.grid.t, request.u, measured.y))
value = setup.cost.value(setup.grid, request.u, measured.y)
record = philc.TrialRecord(
    index=len(history) + 1,
    kind=request.kind,
    t0=t0,
    cost=value.total,
    parts=dict(value.parts),
    delta_t=rest.delta_t,
    reached=rest.reached,
    u=request.u,
    y=measured.y,
    x_start=measured.x[0],
    x_end=measured.x[-1],
    x_after=rest.x,
)
store.append(record, setup.grid)
history.append(record)
store.write_summary(history, cfg)
print(
    f"period {record.index} ({record.kind}): cost {record.cost:.4g}, waited {record.delta_t:.3f} s"
)
