"""`philc status`: where a run stands (periods, last cost, lock holder, integrity)."""

from __future__ import annotations

from pathlib import Path

from ..errors import PhilcError
from ..store import RunStore

__all__ = ["status", "status_text"]


def status(run_dir: str | Path) -> dict:
    """Periods done and planned, status, the learned (last accepted nominal) input's cost and the
    last trial's kind and cost, lock holder and integrity of a run."""
    store = RunStore(run_dir)
    meta = store.read_meta()
    spec = store.read_spec()

    out: dict = {
        "name": spec.name,
        "status": meta.get("status"),
        "planned": int(meta["planned_periods"]),
        "philc_version": meta.get("philc_version"),
        "fingerprint_ok": spec.fingerprint() == meta.get("fingerprint"),
        "lock": store.lock_holder(),
    }
    try:
        setup = store.setup()
        loaded = store.load_history(setup.run_grid)
        h = loaded.history
        h.cost = setup.run_cost  # the noise floor is the cost's
        out.update(done=len(h), integrity="ok", last_cost=h.records[-1].cost if len(h) else None)
        out["last_kind"] = h.records[-1].kind if len(h) else None
        learned = h.learned
        out["learned_cost"] = None if learned is None else learned.cost
        out["learned_period"] = None if learned is None else learned.index
        out["final_cost"] = h.final_cost if h.nominal else None
        out["unsafe"] = [r.index for r in h.records if r.kind == "unsafe"]
        from ..schedulers.floors import binding_floor

        bound = binding_floor(h, spec.scheduler.get("b"))
        out["binding_floor"] = None if bound is None else bound.sentence()
        out["model_disagreement"] = [
            (r.index, float(r.info["disagreement"]))
            for r in h.records
            if r.info and r.info.get("disagreement") is not None
        ]
    except PhilcError as exc:
        out.update(done=len(store.trial_files()), integrity=f"damaged: {exc}", last_cost=None)
    if out["lock"] is not None:
        out["lock_alive"] = store.lock_held()
    return out


def status_text(run_dir: str | Path) -> str:
    """:func:`status` as a few lines of text."""
    s = status(run_dir)
    lines = [
        f"run `{s['name']}` in {run_dir}: {s['status']}, {s['done']} of {s['planned']} periods",
        (
            f"learned input: cost {s['learned_cost']:.6g} (measured in period "
            f"{s['learned_period']}); last trial: {s['last_kind']}, cost {s['last_cost']:.6g}"
            if s.get("learned_cost") is not None
            else "learned input: -"
        ),
        f"integrity: {s['integrity']}; configuration "
        + (
            "unchanged"
            if s["fingerprint_ok"]
            else "CHANGED since the run started (resume will refuse)"
        ),
    ]
    if s.get("unsafe"):
        first = s["unsafe"][:5]
        lines.append(
            f"unsafe trials (left the envelope): {len(s['unsafe'])}, in periods "
            f"{', '.join(map(str, first))}{' ...' if len(s['unsafe']) > 5 else ''}"
        )
    if s.get("binding_floor"):
        lines.append(s["binding_floor"])
    if s.get("model_disagreement"):
        (i0, d0), (i1, d1) = s["model_disagreement"][0], s["model_disagreement"][-1]
        lines.append(
            f"the model's gradient against the measured one: {100 * d0:.2g} % off at the first "
            f"probe (period {i0}), {100 * d1:.2g} % at the last (period {i1})"
        )
    lock = s["lock"]
    if lock is None:
        lines.append("lock: free")
    else:
        state = "running" if s.get("lock_alive") else "stale (process gone)"
        lines.append(
            f"lock: process {lock.get('pid')} on {lock.get('host')} since {lock.get('since')} ({state})"
        )
    return "\n".join(lines)
