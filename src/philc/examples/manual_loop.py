"""Run the experiments by hand, one period at a time, and keep the learning state between sessions.

Each call of this script does ONE period with `philc.step`: the law asks for the next input,
the "rig" applies it (here: a simulated arm; on a real rig, a `philc.CallbackPlant` that plays
the input and records the output), and the period is committed to a run directory together with
the law's state. The next call continues from that stored state, so learning survives restarts,
and `philc status DIR`, `philc plot DIR` and `philc resume DIR` work on the same directory.

    .venv/bin/python examples/manual_loop.py runs/by-hand    # repeat as often as you like
"""

import sys
from pathlib import Path

import philc
from philc.config import RunSpec, build
from philc.store import RunStore

out = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/by-hand")
store = RunStore(out)
with store:  # one writer at a time
    if not store.exists():
        spec = RunSpec.from_dict(
            {"name": "by-hand", "grid": {"dt": 0.01}, "cost": {"tracking": {}}}
        )
        store.create(spec, spec.periods, philc.__version__)
    spec = store.read_spec()
    setup = build(spec)
    history = store.load_history(setup.run_grid).history
    law = setup.law()
    state = history.final_state or setup.initial_state(law)

    rig = setup.plant()  # on a rig: philc.CallbackPlant(grid, m, run, rest)
    if history.records:  # the rig is where the last wait left it
        last = history.records[-1]
        rig.restore(last.x_after, last.t0 + setup.run_grid.L + last.delta_t, len(history))

    state, record = philc.step(rig, law, state, setup.run_cost, setup.schedule())

    store.append(record, setup.run_grid)  # the period and the law's state, committed together
    history.append(record)
    history.final_state = state
    store.write_summary(history, spec)
print(
    f"period {record.index} ({record.kind}): cost {record.cost:.4g}, waited {record.delta_t:.3f} s"
)
