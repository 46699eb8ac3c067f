r"""A plant kind of your own in one file: a damped pendulum, torque at the pivot, in JAX.

:math:`x = (q, p)`, :math:`H = p^2 / (2 m l^2) + m g l (1 - \cos q) - u q`,
:math:`J = \begin{pmatrix} 0 & 1 \\ -1 & 0 \end{pmatrix}`, :math:`R = \operatorname{diag}(0, d)`,
so :math:`y = -\partial H / \partial u = q`; philc closes the PD loop of ``[feedback]`` around
it (:func:`philc.pd_feedback`). Register it once and it is a ``[plant] model`` like the
built-in ones, simulated (in compiled C) and usable as a model-based law's model:

    plugins = ["pendulum_plant.py"]       # in the TOML file, relative to it
    [plant]
    model = "pendulum"
    length = 0.5
"""

import jax.numpy as jnp
import numpy as np

import philc
from philc.config import PLANTS, Param, number, optional, vector


def pendulum(mass, length, damping, gravity):
    """The open-loop pendulum as a port-Hamiltonian system."""
    inertia = mass * length**2

    def hamiltonian(x, u):
        q, p = x[0], x[1]
        return p**2 / (2 * inertia) + mass * gravity * length * (1 - jnp.cos(q)) - u[0] * q

    J = np.array([[0.0, 1.0], [-1.0, 0.0]])
    R = np.diag([0.0, damping])
    return philc.PortHamiltonianSystem(hamiltonian, J, R, 2, 1, name="pendulum")


def closed_loop(p, fb):
    """The plant table ``p`` with its feedback ``fb`` as the closed-loop model."""
    open_loop = pendulum(p["mass"], p["length"], p["damping"], p["gravity"])
    return philc.pd_feedback(open_loop, fb["KP"], fb["KD"], setpoint=fb.get("setpoint"))


PLANTS.register(
    "pendulum",
    doc="A damped pendulum with a torque at its pivot (an example plugin).",
    params={
        "mass": Param(1.0, "bob mass m [kg]", number(positive=True), "float"),
        "length": Param(0.5, "rod length l [m]", number(positive=True), "float"),
        "damping": Param(
            0.2, "viscous damping d at the pivot [N m s/rad]", number(nonnegative=True), "float"
        ),
        "gravity": Param(
            9.81, "gravitational acceleration g [m/s²]", number(nonnegative=True), "float"
        ),
        "x0": Param(
            None,
            "initial state (q, p); the rest point when left out",
            optional(vector(length=2)),
            "list",
        ),
    },
    channels=lambda p: 1,
    channel_names=lambda p: ["θ"],
    feedback_defaults=lambda p: {"KP": [5.0], "KD": [1.0]},
    system=closed_loop,
    replace=True,
)
