"""One compiled program per model structure (philc._structural): plants that differ only in
their numbers share it, its results are jax.jit's to rounding, and they do not depend on which
plant compiled the program."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import philc
from philc import _structural
from philc._structural import split, structural_jit


def _arm(n: int, mass: float = 1.0, kp: float = 20.0, setpoint: float = 0.1):  # noqa: ANN202
    arm = philc.PlanarArm((0.5,) * n, (mass,) * n, (0.02,) * n, friction=(0.1,) * n, gravity=9.81)
    return arm.closed_loop([kp] * n, [5.0] * n, [setpoint] * n)


def _maps(system, u):  # noqa: ANN001, ANN202
    return {
        "H": system.hamiltonian,
        "f": system.dynamics,
        "y": system.output,
        "hessian": system.hessian,
        "jac_f": jax.jacfwd(lambda z: system.dynamics(z, u)),
    }


@pytest.fixture
def fresh_programs(monkeypatch):
    monkeypatch.setattr(_structural, "_PROGRAMS", {})
    monkeypatch.setattr(_structural, "_DERIVED", {})
    monkeypatch.setattr(_structural, "_TEMPLATES", {})


@pytest.mark.parametrize("n", [2, 3])  # 3 joints: the written-out Cholesky's linear solves
def test_plants_of_one_structure_share_one_program_and_agree_with_jit(n, rng, fresh_programs):
    """Three plants with other masses, gains and setpoints: one program per map, and a plant
    that did not compile it gets jax.jit's values to rounding (every map with 2 joints, the
    energy and its Hessian with 3): |Δ| ≤ 1e-13 · max(1, |value|_max) (measured:
    ≤ 4e-15 relative; XLA folds the constants jax.jit bakes in, the shared program receives
    them at run time)."""
    plants = [_arm(n), _arm(n, 1.3, 25.0, 0.2), _arm(n, 0.7, 15.0, -0.3)]
    assert _structural.programs() == 0  # building them compiles nothing (no open-loop check)
    x, u = rng.normal(size=2 * n), rng.normal(size=n)
    for i, system in enumerate(plants):
        for name, fn in _maps(system, u).items():
            args = (x,) if name == "jac_f" else (x, u)
            got = np.asarray(structural_jit(fn)(*args))
            if i == 1 and (n == 2 or name in ("H", "hessian")):  # jax.jit compiles per plant
                want = np.asarray(jax.jit(fn)(*args))
                scale = max(1.0, float(np.max(np.abs(want))))
                np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * scale, err_msg=name)
    assert _structural.programs() == 5


@pytest.mark.parametrize("n", [2, 3])
def test_derived_maps_are_traced_once_per_structure(n, rng, fresh_programs):
    """``PortHamiltonianSystem._program``: a derived function (here the Jacobian of the vector
    field and a Newton step's Hessian) is traced once for all plants of a structure — only
    each plant's Hamiltonian is traced — and gives jax.jit's values on that plant to
    1e-13 · max(1, |value|_max) (the same primitives; XLA folds the constants jax.jit bakes
    in)."""
    traced = []

    def jac_f(s, z):
        traced.append(1)
        return jax.jacfwd(lambda zz: s.dynamics(zz, jnp.zeros(s.n_inputs)))(z)

    plants = [_arm(n), _arm(n, 1.3, 25.0, 0.2), _arm(n, 0.7, 15.0, -0.3)]
    before = _structural.programs()
    x = rng.normal(size=2 * n)
    for system in plants:
        got = np.asarray(system._program("test-jac-f", jac_f)(x))
        want = np.asarray(jax.jit(lambda z, s=system: jac_f(s, z))(x))
        scale = max(1.0, float(np.max(np.abs(want))))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * scale)
    assert len(traced) == 1 + len(plants)  # once shared, once per plant for jax.jit here
    assert _structural.programs() == before + 1
    for system in plants:  # the per-plant part: one first-order trace of H, then cached
        assert system._program("test-jac-f", jac_f) is system._program("test-jac-f", jac_f)


def test_a_derived_map_does_not_depend_on_which_plant_compiled_it(rng, monkeypatch):
    x = rng.normal(size=6)

    def hess(s, z):
        return jax.hessian(lambda zz: s.hamiltonian(zz, jnp.zeros(s.n_inputs)))(z)

    monkeypatch.setattr(_structural, "_DERIVED", {})
    alone = np.asarray(_arm(3, 1.3, 25.0, 0.2)._program("test-hess", hess)(x))
    monkeypatch.setattr(_structural, "_DERIVED", {})
    _arm(3)._program("test-hess", hess)(x)
    after = np.asarray(_arm(3, 1.3, 25.0, 0.2)._program("test-hess", hess)(x))
    np.testing.assert_array_equal(after, alone)


def test_a_plants_values_do_not_depend_on_which_plant_compiled_the_program(rng, monkeypatch):
    """The property a sweep relies on: a point computed after others equals the point alone."""
    x, u = rng.normal(size=6), rng.normal(size=3)
    b = _arm(3, 1.3, 25.0, 0.2)
    monkeypatch.setattr(_structural, "_PROGRAMS", {})
    alone = {k: np.asarray(structural_jit(f)(x, u)) for k, f in _maps(b, u).items() if k != "jac_f"}
    monkeypatch.setattr(_structural, "_PROGRAMS", {})
    a = _arm(3)
    for k, f in _maps(a, u).items():
        if k != "jac_f":
            structural_jit(f)(x, u)
    after = {k: np.asarray(structural_jit(f)(x, u)) for k, f in _maps(b, u).items() if k != "jac_f"}
    for k in alone:
        np.testing.assert_array_equal(after[k], alone[k], err_msg=k)


def test_the_key_is_the_structure_and_the_parameters_are_the_numbers():
    x, u = np.zeros(4), np.zeros(2)
    keys = {}
    for label, system in (
        ("a", _arm(2)),
        ("b", _arm(2, 2.0, 30.0, 0.4)),
        ("zero setpoint", _arm(2, setpoint=0.0)),  # the shift q - q_r is dropped: another code
        ("3 joints", _arm(3)),
    ):
        xx, uu = np.zeros(2 * system.n_inputs), np.zeros(system.n_inputs)
        keys[label], params = split(jax.make_jaxpr(system.hamiltonian)(xx, uu))
        if label == "b":
            assert 30.0 in params["float64"] and 0.4 in params["float64"]
    assert keys["a"] == keys["b"]
    assert len({keys["a"], keys["zero setpoint"], keys["3 joints"]}) == 3
    del x, u


def test_what_it_cannot_split_is_jitted_as_before(rng):
    """A scan (a jaxpr inside a parameter) or a callback: jax.jit's program, same values."""

    def rolled(x):  # noqa: ANN001, ANN202
        return jax.lax.scan(lambda c, _: (0.9 * c + 0.1, c), x, None, length=5)[1]

    x = rng.normal(size=3)
    np.testing.assert_array_equal(structural_jit(rolled)(x), jax.jit(rolled)(x))
    with pytest.raises(_structural._NotStraight):
        split(jax.make_jaxpr(rolled)(x))


def test_integer_constants_are_part_of_the_structure(rng):
    """Indices shape the computation: two gathers with other indices are two structures."""
    x = jnp.asarray(rng.normal(size=4))
    k1, _ = split(jax.make_jaxpr(lambda v: v[np.array([0, 2])] * 3.0)(x))
    k2, _ = split(jax.make_jaxpr(lambda v: v[np.array([1, 3])] * 3.0)(x))
    assert k1 != k2
