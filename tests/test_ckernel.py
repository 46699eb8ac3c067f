"""Trials as C generated from the model's jaxprs: equal to XLA's scan to rounding, every
translated primitive against JAX, the fall-backs to XLA, and the on-disk kernel cache.

Tolerances: C and XLA run the same operations in the same order without fused multiply-adds,
so they differ only where their sines, cosines, … or the summation order inside a dot differ
(an ulp or two); over 4000 RK4 steps of the models below that stays below 1e-14 (measured
9e-15 at most), so 1e-12 leaves a factor 100 and still fails for any wrong operation.
"""

import ctypes
import os
import subprocess
import sys
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import philc
from philc import _ckernel, _ctext
from philc._jaxpr_c import PRELUDE, translate
from philc.errors import PhilcWarning, SimulationError
from philc.simulation import _compiled
from philc.systems.planar_arm import PlanarArm

pytestmark = pytest.mark.skipif(_ckernel._compiler() is None, reason="no C compiler")


def _nonlinear_port() -> philc.PortHamiltonianSystem:
    """A pendulum whose input enters H nonlinearly (y = -dH/du depends on the state)."""

    def H(x, u):  # noqa: ANN001, ANN202
        q, p = x[0], x[1]
        return (
            0.5 * p**2 / (1.0 + 0.1 * jnp.tanh(q) ** 2)
            + 2.0 * (1 - jnp.cos(q))
            - (q + 0.2 * jnp.sin(q)) * u[0]
        )

    return philc.PortHamiltonianSystem(
        H, np.array([[0.0, 1.0], [-1.0, 0.0]]), np.diag([0.0, 0.3]), 2, 1, name="pendulum"
    )


def _systems() -> dict[str, philc.PortHamiltonianSystem]:
    out = {"paper arm": philc.TwoLinkArm().closed_loop()}
    for n in (1, 3, 7):  # 1: no coupling; 3: the first general recursion; 7: the largest
        arm = PlanarArm([0.5] * n, [1.0 + 0.1 * i for i in range(n)], [0.01] * n, gravity=9.81)
        out[f"planar {n}"] = arm.closed_loop([30.0] * n, [5.0] * n, gravity_compensation=True)
    out["chain"] = philc.mass_spring_damper_chain([1.0, 2.0, 0.5], [3.0, 1.0, 2.0], [0.1, 0.2, 0.3])
    out["pendulum"] = _nonlinear_port()
    return out


SYSTEMS = _systems()


# 7 links: XLA takes 8.5 s to compile its scan; 3 links take every path of the recursion
@pytest.mark.parametrize("name", [n for n in SYSTEMS if n != "planar 7"])
def test_c_trials_equal_the_xla_scan(name, rng) -> None:
    system = SYSTEMS[name]
    assert philc.trial_backend(system) == "C"
    grid = philc.TimeGrid(4.0, 1e-3)
    u = rng.normal(size=(grid.n_nodes, system.n_inputs))
    x0 = 0.2 * rng.normal(size=system.n_states)
    c = philc.simulate(system, grid, u, x0)
    x, y = (np.asarray(a) for a in _compiled(system, grid.dt, batched=False)(x0, u))
    assert np.max(np.abs(x)) > 0.05  # the trial moves
    np.testing.assert_allclose(c.x, x, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(x))))
    np.testing.assert_allclose(c.y, y, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(y))))


@pytest.mark.parametrize("name", ["paper arm", "planar 3", "planar 7", "chain"])
def test_batches_step_trials_together_without_changing_any(name, rng) -> None:
    """Trials stepped side by side (4, 2 or 1 at a time) are bit-identical to single trials,
    whatever the batch size and thread split."""
    system = SYSTEMS[name]
    grid = philc.TimeGrid(0.5, 1e-3)
    U = rng.normal(size=(7, grid.n_nodes, system.n_inputs))
    X0 = 0.2 * rng.normal(size=(7, system.n_states))
    single = [philc.simulate(system, grid, U[b], X0[b]) for b in range(7)]
    for threads in (1, 2, 3):
        batch = philc.simulate_batch(system, grid, U, X0, threads=threads)
        for b in range(7):
            np.testing.assert_array_equal(batch.x[b], single[b].x)
            np.testing.assert_array_equal(batch.y[b], single[b].y)


@jax.custom_vjp
def _custom_vjp(z):  # noqa: ANN001, ANN202
    return jnp.sin(z) * z


_custom_vjp.defvjp(lambda z: (_custom_vjp(z), z), lambda z, g: (g * jnp.cos(z),))


def _many_ops(x, gather: bool = False):  # noqa: ANN001, ANN202
    """Every primitive the translation covers, on 12 inputs (and a gather, which it does not)."""
    a, b, M = x[:3], x[3:6], x[:9].reshape(3, 3)
    t = [
        jnp.sin(a), jnp.cos(b), jnp.tan(0.3 * a), jnp.exp(0.5 * a), jnp.log(1 + b**2),
        jnp.log1p(a**2), jnp.expm1(b), jnp.sqrt(1 + a**2), jax.lax.rsqrt(2 + b**2),
        jnp.tanh(a), jnp.arctan2(a, b), jnp.power(1 + a**2, 2.5), jnp.abs(b), jnp.sign(a),
        jnp.maximum(a, b), jnp.minimum(a, b), jnp.where(a > b, a, -b), jnp.clip(a, -0.5, 0.5),
        jnp.cumsum(a), jnp.cumprod(b), jnp.flip(a), a**-3, a**5, jnp.floor(3 * a),
        jnp.ceil(3 * b), jnp.round(3 * a), jax.nn.sigmoid(a), jax.scipy.special.erf(b),
        jnp.square(b), jnp.cbrt(a), jnp.arcsinh(a), jnp.arcsin(jnp.tanh(b)), jnp.cosh(a),
        jnp.exp2(b), jnp.arccos(0.5 * jnp.tanh(a)), jnp.arctan(b), jnp.sinh(b),
        jnp.arccosh(2 + a**2), jnp.arctanh(0.5 * jnp.tanh(b)), jax.lax.rem(3 * a, 0.7 + b**2),
        (a > 0).astype(float) + jnp.logical_and(a > 0, b < 0) - jnp.logical_or(a < 0, b > 0),
        jnp.isfinite(a / (b - b)).astype(float), jnp.arange(3.0) * a,
        M @ a, M.T @ b, jnp.einsum("ij,jk->ik", M, M).sum(0), jnp.einsum("i,i->", a, b)[None],
        jnp.einsum("bij,bj->bi", jnp.stack([M, M.T]), jnp.stack([a, b])).ravel(),
        M.sum(1), M.prod(0), M.max(1), M.min(0), jnp.pad(a, (2, 1))[1:4], jnp.concatenate([a, b])[2:5],
        jax.lax.dynamic_slice(x, (4,), (3,)), jax.lax.dynamic_update_slice(a, b[:2], (1,)),
        jnp.linalg.norm(a)[None], (a * 0.0 + 1.0) * (b + 0.0) - 0.0, 0.0 - a / 1.0,
        jax.lax.clamp(-0.5, a, 0.5), (a >= b) + (a <= 0.1) + (a == a) * 2.0 + (a != b) * 4.0,
        jnp.logical_not(a > 0) + 2.0 * jnp.logical_xor(a > 0, b > 0),
        jnp.all(M > -1, axis=0) + 2.0 * jnp.any(M > 0.5, axis=1), jax.lax.cummax(a),
        jax.lax.cummin(b), jnp.split(x, [4])[1][:3], jnp.squeeze(M[:1], 0),
        jax.scipy.special.erfc(a), jax.scipy.special.gammaln(1 + a**2), jnp.nextafter(a, b),
        jax.nn.relu(a) + jnp.logaddexp(a, b), _custom_vjp(b), jax.checkpoint(jnp.sin)(b) ** 2,
        jax.lax.stop_gradient(a) * b, jnp.array(a, copy=True) + jax.lax.optimization_barrier(b),
    ]  # fmt: skip
    if gather:
        t.append(x[jnp.array([2, 0, 1])])
    return jnp.concatenate([jnp.atleast_1d(v) for v in t])


def _compiled_c(fn, n_in: int, tmp_path, lanes: int = 1, params: bool = True):  # noqa: ANN001, ANN202
    """``fn`` translated and compiled: its float constants read from ``p`` at run time
    (``params``, as kernels are built) or written into the text as literals."""
    n_out = int(np.prod(jax.eval_shape(fn, jnp.zeros(n_in)).shape))
    values: list[float] | None = [] if params else None
    f = translate("f", jax.make_jaxpr(fn)(jnp.zeros(n_in)), n_out, values)
    p = np.array((values or []) + [0.0])
    name = "f" if lanes == 1 else f"f{lanes}"
    text = (
        PRELUDE
        + f.source(lanes)
        + f"void call(const double *a, const double *p, double *o) {{ {name}(a, p, o); }}\n"
    )
    lib = ctypes.CDLL(str(_ckernel._build(text, _ckernel._compiler(), tmp_path)))
    ptr = ctypes.POINTER(ctypes.c_double)

    def call(x: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=float)
        out = np.empty(lanes * n_out)
        lib.call(x.ctypes.data_as(ptr), p.ctypes.data_as(ptr), out.ctypes.data_as(ptr))
        return out

    call.n_params = p.size - 1
    return call, n_out


def _primitives(jaxpr, found: set[str]) -> set[str]:  # noqa: ANN001
    """The names of the primitives in ``jaxpr`` and in every jaxpr inside its equations."""
    for eqn in jaxpr.eqns:
        found.add(eqn.primitive.name)
        for value in eqn.params.values():
            for sub in value if isinstance(value, (list, tuple)) else [value]:
                inner = getattr(sub, "jaxpr", sub)
                if hasattr(inner, "eqns"):
                    _primitives(inner, found)
    return found


def test_the_primitive_test_covers_the_count_the_claims_state() -> None:
    """docs/claims.md: the translation is tested on 87 distinct primitives in one function on
    JAX 0.10 (86 on 0.6, the lowest JAX allowed: one fewer primitive in its jaxpr), each of
    which it translates (the next test compiles them all)."""
    names = _primitives(jax.make_jaxpr(_many_ops)(jnp.zeros(12)).jaxpr, set())
    assert len(names) >= 86, sorted(names)


@pytest.mark.parametrize("params", [True, False], ids=["constants as parameters", "literals"])
def test_every_translated_primitive_matches_jax(tmp_path, rng, params) -> None:
    call, n_out = _compiled_c(_many_ops, 12, tmp_path, params=params)
    f = jax.jit(_many_ops)
    assert n_out > 150
    assert (call.n_params > 10) == params
    for _ in range(20):  # (absolute 1e-14: XLA's lgamma near 1 differs from libm's by 1e-15)
        x = rng.normal(size=12)
        np.testing.assert_allclose(call(x), np.asarray(f(x)), rtol=1e-13, atol=1e-14)
    with pytest.raises(philc._jaxpr_c.Unsupported, match="primitive 'gather'"):
        _compiled_c(lambda x: _many_ops(x, gather=True), 12, tmp_path)


def test_constants_as_parameters_give_the_literals_results_bit_for_bit(tmp_path, rng) -> None:
    """Reading the constants at run time changes no result: the same IEEE operations on the
    same values (what lets one kernel serve every plant of a structure)."""
    with_p, _ = _compiled_c(_many_ops, 12, tmp_path, params=True)
    literal, _ = _compiled_c(_many_ops, 12, tmp_path, params=False)
    for _ in range(50):
        x = rng.normal(size=12)
        np.testing.assert_array_equal(with_p(x), literal(x))


def test_lanes_evaluate_independent_points_identically(tmp_path, rng) -> None:
    single, _ = _compiled_c(_many_ops, 12, tmp_path)
    wide, _ = _compiled_c(_many_ops, 12, tmp_path, lanes=3)
    X = rng.normal(size=(3, 12))
    np.testing.assert_array_equal(wide(X.ravel()), np.concatenate([single(x) for x in X]))


def test_a_model_outside_the_translation_runs_in_xla(rng) -> None:
    """A Hamiltonian written with jnp.linalg.solve (an LU factorisation, not translated)."""
    M = np.array([[2.0, 0.3], [0.3, 1.0]])

    def H(x, u):  # noqa: ANN001, ANN202
        return (
            0.5 * x[2:] @ jnp.linalg.solve(jnp.asarray(M) * (1 + 0.1 * jnp.cos(x[1])), x[2:])
            - x[:2] @ u
        )

    J = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.eye(2), np.zeros((2, 2))]])
    system = philc.PortHamiltonianSystem(H, J, np.diag([0, 0, 0.5, 0.5]), 4, 2, name="lu")
    backend = philc.trial_backend(system)
    assert backend.startswith("XLA: not translatable to C (primitive 'lu'"), backend
    grid = philc.TimeGrid(1.0, 1e-2)
    u = rng.normal(size=(grid.n_nodes, 2))
    x, _ = _compiled(system, grid.dt, batched=False)(np.zeros(4), u)
    np.testing.assert_array_equal(philc.simulate(system, grid, u, np.zeros(4)).x, x)


def test_switched_off_or_without_a_working_compiler_trials_run_in_xla(monkeypatch, tmp_path, rng):
    grid = philc.TimeGrid(1.0, 1e-3)
    u = rng.normal(size=(grid.n_nodes, 2))
    c = philc.simulate(philc.TwoLinkArm().closed_loop(), grid, u, np.zeros(4))
    monkeypatch.setenv("PHILC_C_KERNELS", "0")
    system = philc.TwoLinkArm().closed_loop()
    assert philc.trial_backend(system) == "XLA: PHILC_C_KERNELS=0"
    xla = philc.simulate(system, grid, u, np.zeros(4))
    np.testing.assert_allclose(xla.x, c.x, rtol=0, atol=1e-12)

    monkeypatch.setenv("PHILC_C_KERNELS", str(tmp_path / "empty"))
    monkeypatch.setenv("CC", "false")  # a "compiler" that always fails
    system = philc.TwoLinkArm().closed_loop()
    with pytest.warns(
        PhilcWarning, match="compiling two-link arm .* in C failed, so it runs in XLA"
    ):
        backend = philc.trial_backend(system)
    assert backend.startswith("XLA: compilation failed")
    np.testing.assert_array_equal(philc.simulate(system, grid, u, np.zeros(4)).x, xla.x)

    monkeypatch.setattr(_ckernel, "_compiler", lambda: None)
    system = philc.TwoLinkArm().closed_loop()
    assert philc.trial_backend(system) == "XLA: no C compiler found ($CC, cc or gcc)"


def test_a_blow_up_is_reported_at_the_same_node_as_in_xla(monkeypatch) -> None:
    system = philc.PortHamiltonianSystem(
        lambda x, u: -0.25 * x[0] ** 4 + 0.5 * x[1] ** 2 - x[0] * u[0],
        np.array([[0.0, 1.0], [-1.0, 0.0]]), np.zeros((2, 2)), 2, 1, name="blow-up",
    )  # fmt: skip
    g = philc.TimeGrid(4.0, 1e-3)
    times = []
    for setting in (os.environ["PHILC_C_KERNELS"], "0"):
        monkeypatch.setenv("PHILC_C_KERNELS", setting)
        with pytest.raises(SimulationError) as info:
            philc.simulate(system, g, g.zeros(1), np.array([1.0, 0.0]))
        times.append(info.value.time)
    assert philc.trial_backend(system) == "XLA: PHILC_C_KERNELS=0"
    assert times[0] == times[1] and 1.5 < times[0] < 2.0


_SCRIPT = """
import sys, numpy as np, philc
grid = philc.TimeGrid(1.0, 1e-3)
u = np.stack([np.sin(grid.t), np.cos(3 * grid.t)], -1)
system = philc.TwoLinkArm().closed_loop()
np.save(sys.argv[1], philc.simulate(system, grid, u, np.zeros(4)).x)
print(philc.trial_backend(system))
"""


def test_a_second_process_loads_the_compiled_kernel(tmp_path) -> None:
    env = dict(os.environ, PHILC_C_KERNELS=str(tmp_path / "kernels"))
    runs = []
    for name in ("a.npy", "b.npy"):
        out = subprocess.run(
            [sys.executable, "-c", _SCRIPT, str(tmp_path / name)],
            env=env, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert out.returncode == 0, out.stderr
        assert out.stdout.split()[-1] == "C"
        files = sorted((tmp_path / "kernels").iterdir())
        runs.append([(f.name, f.stat().st_ino) for f in files])  # a new build: a new inode
    assert len(runs[0]) == 1 and runs[0][0][0].endswith(".so")
    assert runs[1] == runs[0]  # not compiled again (nor any temporary left behind)
    np.testing.assert_array_equal(np.load(tmp_path / "a.npy"), np.load(tmp_path / "b.npy"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert (
            _ckernel.source(philc.TwoLinkArm().closed_loop())[0]
            == _ckernel.source(philc.TwoLinkArm().closed_loop())[0]
        )  # the hash is of a deterministic text


RUN = """
name = "backend"
[grid]
dt = 0.01
[cost.tracking]
reference = "rest-to-rest"
[law]
kind = "variational-symmetry"
gain = 120.0
[scheduler]
periods = 6
"""


def test_a_run_records_its_backend_and_resume_notes_a_change(tmp_path, monkeypatch) -> None:
    from philc.engine.runner import resume_run, run_spec
    from philc.store import RunStore

    config = tmp_path / "run.toml"
    config.write_text(RUN)
    whole = run_spec(config)
    run_spec(config, tmp_path / "run", periods=3)
    assert RunStore(tmp_path / "run").read_meta()["trials"] == "C"
    monkeypatch.setenv("PHILC_C_KERNELS", "0")
    resumed = resume_run(tmp_path / "run", periods=6)
    assert any("computed as C, here as XLA: PHILC_C_KERNELS=0" in n for n in resumed.notes)
    costs = [r.cost for r in resumed.records]
    np.testing.assert_array_equal(costs[:3], [r.cost for r in whole.records[:3]])
    np.testing.assert_allclose(costs, [r.cost for r in whole.records], rtol=1e-10)


def test_an_unwritable_kernel_directory_still_gives_c_trials(monkeypatch, tmp_path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")  # a directory cannot be made under a file (not even by root)
    monkeypatch.setenv("PHILC_C_KERNELS", str(blocker / "c"))
    _ckernel._scratch.cache_clear()
    try:
        with pytest.warns(PhilcWarning, match="cannot be written; kernels are compiled into"):
            assert philc.trial_backend(_nonlinear_port()) == "C"
    finally:
        _ckernel._scratch.cache_clear()


def test_the_kernel_directory_keeps_the_recently_used_within_its_cap(monkeypatch, tmp_path):
    monkeypatch.setenv("PHILC_C_KERNELS", str(tmp_path))

    def chain(k: int, d: float = 0.1):  # noqa: ANN202 - k masses: one structure per k
        return philc.mass_spring_damper_chain([1.0] * k, [1.0] * k, [d] * k)

    first = _ckernel.kernel_for(chain(1))
    paths = [_ckernel.kernel_for(chain(k)).path for k in (2, 3)]
    sizes = [p.stat().st_size for p in paths]
    first.path.unlink()
    _ckernel.kernel_for(chain(1, 0.2))  # written again (a new inode), then the older two
    for p in paths:
        os.utime(p)  # the older two used more recently
    monkeypatch.setattr(_ckernel, "MAX_BYTES", sum(sizes) + 16)
    again = _ckernel.kernel_for(chain(2, 0.3))  # a structure met before: no build, no eviction
    assert again.path == paths[0]
    monkeypatch.setattr(_ckernel, "MAX_BYTES", sum(sizes) + 16)
    _ckernel._evict(tmp_path, keep=paths[1])
    assert sorted(p.name for p in tmp_path.glob("*.so")) == sorted(p.name for p in paths)
    assert not first.path.exists()  # the least recently used went
    np.testing.assert_array_equal(  # and a model whose kernel went is compiled again
        _ckernel.kernel_for(chain(1)).rollout(np.ones((1, 2)), np.zeros((1, 11, 1)), 0.1)[0],
        first.rollout(np.ones((1, 2)), np.zeros((1, 11, 1)), 0.1)[0],
    )


def test_plants_of_one_structure_share_one_kernel(monkeypatch, tmp_path):
    """Parameters are run-time inputs: plants that differ only in their numbers (masses,
    lengths, gains, friction, setpoint) share one compiled file, each computing its own
    trial (equal to its XLA trial to rounding); a plant whose damping is 0 (a term the
    translation drops) or with another joint count is another structure."""
    monkeypatch.setenv("PHILC_C_KERNELS", str(tmp_path))
    grid = philc.TimeGrid(1.0, 0.01)
    u = 0.3 * np.sin(np.linspace(0, 6, grid.n_nodes))[:, None] * np.ones(2)

    def arm(m, KD, friction=(0.5, 0.5, 0.5), setpoint=(0.1, 0.2, 0.3), n=2):  # noqa: ANN001, ANN202
        a = philc.PlanarArm(
            (1.0, 0.8, 0.5)[:n], m[:n], (0.3, 0.2, 0.1)[:n], friction=friction[:n], gravity=9.81
        )
        return a.closed_loop([20.0, 10.0, 5.0][:n], KD[:n], setpoint[:n])

    plants = [arm((2.0, 1.5), (12.0, 3.5)), arm((2.9, 1.1), (10.0, 4.0), (0.3, 0.7), (0.2, -0.1))]
    kernels = [_ckernel.kernel_for(s) for s in plants]
    assert kernels[0].path == kernels[1].path and len(list(tmp_path.glob("*.so"))) == 1
    assert not np.array_equal(kernels[0].params, kernels[1].params)
    for s in plants[1:]:  # the plant that did not compile the kernel
        c = philc.simulate(s, grid, u, np.zeros(4))
        with monkeypatch.context() as m:
            m.setenv("PHILC_C_KERNELS", "0")
            x = philc.simulate(s, grid, u, np.zeros(4))
        np.testing.assert_allclose(c.y, x.y, rtol=0, atol=1e-12)
    undamped = arm((2.0, 1.5), (0.0, 3.5), (0.0, 0.5))  # joint 1's damping d1 + KD1 = 0
    other = [undamped, arm((2.0, 1.5), (12.0, 3.5), (0.0, 0.5)), arm((2, 1, 1), (9, 5, 2), n=3)]
    paths = [_ckernel.kernel_for(s).path for s in [*plants, *other]]
    assert paths[3] == paths[0] and len(set(paths)) == 3  # friction 0 with KD > 0: the same


@pytest.mark.parametrize("n", [2, 3])  # 3 links: the Hamiltonian's linear solve
def test_a_structures_shared_jaxprs_give_the_plants_own_trial_bit_for_bit(monkeypatch, tmp_path, n):
    """The kernel of a plant is translated from its structure's jaxprs, traced once, with its
    numbers bound as constants; its trials equal those of the kernel translated from the
    plant's own jaxprs (traced on it, as before) bit for bit."""
    monkeypatch.setenv("PHILC_C_KERNELS", str(tmp_path))
    grid = philc.TimeGrid(1.0, 0.01)
    u = 0.3 * np.sin(np.linspace(0, 6, grid.n_nodes))[:, None] * np.ones(n)

    def arm(m):  # noqa: ANN001, ANN202
        a = philc.PlanarArm((1.0, 0.8, 0.5)[:n], m, (0.3, 0.2, 0.1)[:n], (0.5,) * n, gravity=9.81)
        return a.closed_loop([20.0, 10.0, 5.0][:n], [12.0, 3.5, 2.0][:n], [0.1, 0.2, 0.3][:n])

    masses = [(2.0, 1.5, 1.0)[:n], (2.9, 1.1, 0.7)[:n]]
    shared = [philc.simulate(arm(m), grid, u, np.zeros(2 * n)) for m in masses]

    def own(self):  # noqa: ANN001, ANN202 - the plant's own trace, as before templates
        x, v = jnp.zeros(self.n_states), jnp.zeros(self.n_inputs)
        return jax.make_jaxpr(self.dynamics)(x, v), jax.make_jaxpr(self.output)(x, v)

    monkeypatch.setattr(philc.PortHamiltonianSystem, "_trial_jaxprs", own)
    for m, trial in zip(masses, shared, strict=True):
        alone = philc.simulate(arm(m), grid, u, np.zeros(2 * n))
        np.testing.assert_array_equal(trial.x, alone.x)
        np.testing.assert_array_equal(trial.y, alone.y)


@pytest.mark.parametrize("n", [2, 3])
def test_a_known_structure_gives_a_plant_its_own_translation_without_translating(monkeypatch, n):
    """The C text and parameter vector a plant gets from the translations kept for its
    structure (trials and step Jacobians) are those of translating its own jaxprs, for plants
    of one pattern and of another (a damping of 0 is a literal); only a new pattern, or a
    new structure, is translated."""
    from philc._ckernel_jacobians import jacobian_source

    def arm(m, KD, friction=(0.5, 0.5, 0.5)):  # noqa: ANN001, ANN202
        a = philc.PlanarArm(
            (1.0, 0.8, 0.5)[:n], m[:n], (0.3, 0.2, 0.1)[:n], friction=friction[:n], gravity=9.81
        )
        return a.closed_loop([20.0, 10.0, 5.0][:n], KD[:n], [0.1, 0.2, 0.3][:n])

    def plants() -> list:  # new objects each time: nothing cached on a system
        return [
            arm((2.0, 1.5, 1.1), (12.0, 3.5, 2.0)),
            arm((2.13, 1.47, 1.09), (10.0, 4.0, 1.0), (0.3, 0.7, 0.2)),
            arm((1.7, 1.3, 0.9), (0.0, 4.0, 1.0), (0.0, 0.7, 0.2)),  # d1 + KD1 = 0
            arm((2.2, 0.9, 1.2), (0.0, 2.0, 3.0), (0.0, 0.4, 0.1)),  # the same pattern
            philc.TwoLinkArm(b1=2.5, KD=(9.0, 3.0)).closed_loop(),  # another structure
        ]

    def both(s):  # noqa: ANN001, ANN202
        return _ckernel.source(s), jacobian_source(s)

    alone = []
    for s in plants():
        monkeypatch.setattr(_ctext, "_KEPT", {})
        alone.append(both(s))
    monkeypatch.setattr(_ctext, "_KEPT", {})
    calls = []
    real = _ctext.translate
    monkeypatch.setattr(_ctext, "translate", lambda *a: calls.append(a[0]) or real(*a))
    kept = [both(s) for s in plants()]
    assert calls.count("philc_g") == 3 and calls.count("philc_gj") == 3  # 3 patterns
    for (trial, jac), (trial_0, jac_0) in zip(kept, alone, strict=True):
        assert trial[:2] == trial_0[:2] and jac[0] == jac_0[0]  # text (and lanes)
        np.testing.assert_array_equal(trial[2], trial_0[2])
        np.testing.assert_array_equal(jac[1], jac_0[1])
    assert not np.array_equal(kept[0][0][2], kept[1][0][2])  # each plant its own numbers


def test_a_translator_failure_leaves_the_trial_to_xla(monkeypatch, rng) -> None:
    def broken(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        raise KeyError("padding_config")

    monkeypatch.setattr(_ctext, "translate", broken)
    monkeypatch.setattr(_ctext, "_KEPT", {})  # no translation kept from another test
    system = _nonlinear_port()
    with pytest.warns(PhilcWarning, match="raised KeyError.*runs in XLA"):
        assert philc.trial_backend(system).startswith("XLA: translation failed (KeyError")
    grid = philc.TimeGrid(1.0, 1e-2)
    u = rng.normal(size=(grid.n_nodes, 1))
    x, _ = _compiled(system, grid.dt, batched=False)(np.zeros(2), u)
    np.testing.assert_array_equal(philc.simulate(system, grid, u, np.zeros(2)).x, x)


# -- step Jacobians (philc._ckernel_jacobians) ------------------------------------------------
# The C kernel sums the same derivatives as jax.jacfwd of the RK4 step in another order
# (stage by stage): measured 8e-15 of each block's largest entry at most on these models
# (4e-16 on the arm), so 1e-12 leaves a factor 100 and fails for any wrong term.
@pytest.mark.parametrize("name", [n for n in SYSTEMS if n != "planar 7"])
def test_c_step_jacobians_equal_jaxs_jacfwd_of_the_step(name, rng) -> None:
    from philc import linearize
    from philc._ckernel_jacobians import jacobian_kernel_for

    system = SYSTEMS[name]
    assert jacobian_kernel_for(system) is not None
    grid = philc.TimeGrid(1.0, 2e-3)
    u = rng.normal(size=(grid.n_nodes, system.n_inputs))
    x = philc.simulate(system, grid, u, 0.2 * rng.normal(size=system.n_states)).x
    assert np.max(np.abs(x)) > 0.05  # the trajectory moves
    c = linearize.step_jacobians(system, grid, x, u)
    ref = linearize._step_jacobians_xla(system, grid, x, u)
    for block in ("A", "B0", "B1", "C", "D"):
        a, b = getattr(c, block), getattr(ref, block)
        assert a.shape == b.shape
        scale = max(np.max(np.abs(b)), 1e-300)
        assert np.max(np.abs(a - b)) <= 1e-12 * scale, (block, np.max(np.abs(a - b)) / scale)


def test_step_jacobians_share_a_kernel_per_structure_and_switch_off_to_xla(
    monkeypatch, tmp_path, rng
):
    from philc import linearize
    from philc._ckernel_jacobians import jacobian_kernel_for

    monkeypatch.setenv("PHILC_C_KERNELS", str(tmp_path))
    grid = philc.TimeGrid(1.0, 1e-2)
    arms = [
        philc.TwoLinkArm(b1=b1, KD=(kd, 3.5)).closed_loop() for b1, kd in ((2.3, 12.0), (3.1, 9.0))
    ]
    kernels = [jacobian_kernel_for(a) for a in arms]
    assert kernels[0].path == kernels[1].path and len(list(tmp_path.glob("*.so"))) == 1
    u = 0.3 * rng.normal(size=(grid.n_nodes, 2))
    x = philc.simulate(arms[1], grid, u, np.zeros(4)).x
    c = linearize.step_jacobians(arms[1], grid, x, u)
    monkeypatch.setenv("PHILC_C_KERNELS", "0")
    assert jacobian_kernel_for(arms[1]) is None
    xla = linearize.step_jacobians(arms[1], grid, x, u)  # the XLA program
    np.testing.assert_allclose(c.A, xla.A, rtol=0, atol=1e-12 * np.max(np.abs(xla.A)))
    assert not np.array_equal(c.A, linearize.step_jacobians(arms[0], grid, x, u).A)
