r"""A cost term of your own in one file: the output's rate, :math:`\tfrac12 k \int |\dot y|^2 dt`.

On the grid :math:`\dot y` is the forward difference :math:`(y_{k+1} - y_k)/\Delta t`, so the
term is :math:`\tfrac12 k \sum_k |y_{k+1} - y_k|^2 / \Delta t = \tfrac12 k\, y^\top D^\top D y`
and its gradient, as the Riesz representer for the grid's inner product
:math:`\langle a, b\rangle = \sum_k w_k a_k^\top b_k`, is :math:`\Gamma_y = k W^{-1} D^\top D y`
(W the trapezoid weights). The term is quadratic: ``hess_y`` applies the same operator.
Register it once and it is a ``[cost.<name>]`` table like the built-in ones:

    plugins = ["output_rate_cost.py"]     # in the TOML file, relative to it
    [cost.output_rate]
    weight = 1e-3
"""

import numpy as np

from philc.config import COSTS, Param, number


class OutputRate:
    """½ k ∫|ẏ|² dt on a fixed grid (forward differences)."""

    name = "output_rate"

    def __init__(self, grid, weight):
        self.grid, self.weight = grid, float(weight)

    def _dtd(self, y):  # D^T D y / dt, node by node
        d = np.diff(y, axis=0) / self.grid.dt
        out = np.zeros_like(y)
        out[:-1] -= d
        out[1:] += d
        return out

    def value(self, grid, u, y):
        d = np.diff(y, axis=0)
        return 0.5 * self.weight * float(np.sum(d * d)) / grid.dt

    def grad_y(self, grid, u, y):
        return self.hess_y(y)

    def grad_u(self, grid, u, y):
        return np.zeros_like(u)

    def hess_y(self, v):
        v = np.asarray(v, dtype=float)
        return self.weight * self._dtd(v) / self.grid.weights[:, None]

    def hess_u(self, v):
        return np.zeros_like(np.asarray(v, dtype=float))


COSTS.register(
    "output_rate",
    doc="½ k ∫|ẏ|² dt (forward differences): smooth outputs.",
    params={"weight": Param(1e-3, "weight k ≥ 0", number(nonnegative=True), "float")},
    build=lambda p, grid, m: OutputRate(grid, p["weight"]),
    replace=True,
)
