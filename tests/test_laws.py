import numpy as np
import pytest

import philc
from philc import Cost, InputEnergy, TimeSymmetry, Tracking, VariationalSymmetryLaw, ViaPoints
from philc.errors import InvalidArgumentError
from philc.experiments import tracking_reference
from philc.laws import GainSchedule

G = philc.TimeGrid(4.0, 1e-2)
R = philc.reverse


def _paper_run(cost, gain, periods, b):
    plant = philc.SimulatedPlant(philc.TwoLinkArm().closed_loop(), G)
    law = VariationalSymmetryLaw(cost, G, gain, eps=1.0)
    return philc.run_repetitive(plant, law, cost, periods, b)


def _transcribe(probe, update, periods, b):
    """A direct transcription of the paper's two-line laws on a fresh plant."""
    plant = philc.SimulatedPlant(philc.TwoLinkArm().closed_loop(), G)
    ubar, inputs = G.zeros(2), []
    for _ in range(periods // 2):
        inputs.append(ubar)
        y_n = plant.run(ubar).y
        plant.rest(b, 20.0)
        u_p = probe(ubar, y_n)
        inputs.append(u_p)
        y_p = plant.run(u_p).y
        plant.rest(b, 20.0)
        ubar = update(ubar, y_n, y_p)
    return inputs


def test_tracking_law_is_exactly_law_9():
    yd = tracking_reference(G.t)
    K = 120.0
    hist = _paper_run(Cost(Tracking(yd)), K, 12, 0.05)
    want = _transcribe(lambda u, y: u + R(y - yd), lambda u, yn, yp: u - K * R(yp - yn), 12, 0.05)
    for rec, u in zip(hist.records, want, strict=True):
        np.testing.assert_allclose(rec.u, u, rtol=0, atol=1e-12)


def test_optimal_control_law_is_exactly_law_12():
    kd, kt, ku, K = 100.0, 10.0, 1e-3, 2.0
    vp = ViaPoints.from_points(G, [0.0, 2.0, 4.0], [[0, 0], [1, 1], [0, 0]], 0.1, kd)
    F, yd = vp.window[:, None], vp.reference
    cost = Cost(vp, TimeSymmetry(kt), InputEnergy(ku))
    hist = _paper_run(cost, K, 12, 0.02)
    want = _transcribe(
        lambda u, y: u + R(kd * F * (y - yd) + 2 * kt * (y - R(y))),
        lambda u, yn, yp: u * (1 - ku * K) - K * R(yp - yn),
        12,
        0.02,
    )
    for rec, u in zip(hist.records, want, strict=True):
        np.testing.assert_allclose(rec.u, u, rtol=0, atol=1e-12)
    assert hist.kinds == ["nominal", "probe"] * 6


def test_probe_scale_does_not_change_a_linear_gradient(rng):
    """For a linear plant the measured gradient is independent of eps (exact adjoint)."""
    sys_ = philc.mass_spring_damper(1.0, 4.0, 0.5)
    g = philc.TimeGrid(2.0, 1e-2)
    yd = np.sin(np.pi * g.t)[:, None]
    grads = []
    for eps in (1.0, 0.01):
        plant = philc.SimulatedPlant(sys_, g)
        law = VariationalSymmetryLaw(Cost(Tracking(yd)), g, 1.0, eps=eps)
        h = philc.run_ilc(plant, law, law.cost, 2)
        grads.append(h.final_state["gradient"])
    np.testing.assert_allclose(grads[0], grads[1], rtol=0, atol=1e-10 * np.abs(grads[0]).max())


def test_gain_schedule_per_channel_and_callable():
    gs = GainSchedule([1.0, 2.0], 2)
    np.testing.assert_array_equal(gs(5), [1.0, 2.0])
    sched = GainSchedule(lambda i: 10.0 / (1 + i), 2)
    assert float(sched(4)) == 2.0
    with pytest.raises(InvalidArgumentError, match=r"`gain\(3\)` must be finite and non-negative"):
        GainSchedule(lambda i: 1.0 - i, 2)(3)
    with pytest.raises(InvalidArgumentError, match="`gain` must be finite and non-negative"):
        GainSchedule(-1.0, 2)
    with pytest.raises(InvalidArgumentError, match="one value per channel"):
        GainSchedule([1.0, 2.0, 3.0], 2)


def test_law_arguments_are_checked():
    cost = Cost(Tracking(G.zeros(2)))
    with pytest.raises(InvalidArgumentError, match="`eps` must be positive"):
        VariationalSymmetryLaw(cost, G, 1.0, eps=0.0)
    with pytest.raises(InvalidArgumentError, match="`eps` must be positive"):
        VariationalSymmetryLaw(cost, G, 1.0, eps=-0.1)
    with pytest.raises(InvalidArgumentError, match="`gain` must be finite and non-negative"):
        VariationalSymmetryLaw(cost, G, -3.0)
    with pytest.raises(InvalidArgumentError, match=r"`u0` must have shape"):
        VariationalSymmetryLaw(cost, G, 1.0).init(np.zeros((10, 2)))
    with pytest.raises(InvalidArgumentError, match="`cost` must be a philc Cost"):
        VariationalSymmetryLaw(lambda u, y: 0.0, G, 1.0)
    law = VariationalSymmetryLaw(cost, G, 1.0)
    state = law.init(G.zeros(2))
    with pytest.raises(InvalidArgumentError, match="`trial.y` must have shape"):
        law.update(state, philc.Trial(0.0, G.t, G.zeros(2), G.zeros(1)))
    with pytest.raises(InvalidArgumentError, match="must have a `.y`"):
        law.update(state, object())
    with pytest.raises(AttributeError, match="immutable"):
        law.eps = 2.0


def test_stepping_interface_alternates():
    cost = Cost(Tracking(np.ones((G.n_nodes, 2))))
    law = VariationalSymmetryLaw(cost, G, 0.5)
    s0 = law.init(G.zeros(2))
    assert law.request(s0).kind == "nominal" and s0.stage == "nominal"
    s1, out = law.update(s0, philc.Trial(0.0, G.t, G.zeros(2), G.zeros(2)))
    assert out.kind == "nominal" and not out.updated
    req = law.request(s1)
    assert req.kind == "probe" and s1.iteration == 0 and s1.trials == 1
    np.testing.assert_allclose(req.u, -np.ones((G.n_nodes, 2)))  # u + R(y - yd)
    s2, out = law.update(s1, philc.Trial(0.0, G.t, req.u, G.zeros(2)))
    assert s2.iteration == 1 and s2.stage == "nominal" and out.kind == "probe" and out.updated
    # the old states are untouched and requests are pure
    assert s0.stage == "nominal" and s1.stage == "probe"
    np.testing.assert_array_equal(law.request(s1).u, req.u)


def test_hash_entries_is_the_documented_digest_so_stored_runs_stay_readable():
    """Stored trial files and law states carry these digests: the function must keep giving
    SHA-256 over name, then dtype+shape+bytes (arrays) or sorted-key JSON (scalars), in name
    order — computed here from that description, independently of the implementation."""
    import hashlib
    import json

    from philc.laws.state import hash_entries

    items = {
        "z": np.arange(6.0).reshape(2, 3),
        "a": 1.5,
        "m": "ü text",
        "k": {"b": [1, 2.0], "a": None},
        "n": float("nan"),
        "i": np.int64(7),
        "t": True,
    }
    h = hashlib.sha256()
    for key in sorted(items):
        v = items[key]
        h.update(key.encode())
        if isinstance(v, np.ndarray):
            h.update(f"{v.dtype.str}{v.shape}".encode() + v.tobytes())
        else:
            h.update(json.dumps(v, sort_keys=True, default=lambda o: o.item()).encode())
    assert hash_entries(items) == h.hexdigest()


def test_law_state_is_immutable_shares_frozen_arrays_and_hashes_bits():
    from philc.laws import LawState

    u = np.ones((3, 2))
    s = LawState(u, data={"v": np.zeros(2), "k": 1})
    u[0, 0] = 5.0
    assert s.u[0, 0] == 1.0  # an array the caller can still write is copied
    with pytest.raises(ValueError):
        s.u[0, 0] = 3.0
    s2 = s.evolve(trials=1, data={"k": 2})
    assert s2.u is s.u and s2["v"] is s["v"]  # evolve shares the frozen arrays, copies nothing
    assert s.trials == 0 and s["k"] == 1  # the old state is untouched
    again = LawState(np.ones((3, 2)), data={"v": np.zeros(2), "k": 1})
    assert s.same_as(again) and not s.same_as(s2)
    flipped = LawState(np.nextafter(np.ones((3, 2)), 2.0), data={"v": np.zeros(2), "k": 1})
    assert not s.same_as(flipped)  # one ulp is a different state
    assert LawState.from_flat(s.to_flat()).same_as(s)
