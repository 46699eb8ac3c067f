r"""Compiled C step Jacobians: :func:`philc.linearize.step_jacobians` without XLA.

The Jacobians of one RK4 step :math:`x_{k+1} = \Phi(x_k, u_k, u_{k+1})` of
:func:`philc.simulation.rk4_step` are the forward-mode chain rule through its four stages,

.. math::

    \dot k_i = F_x(\xi_i, \upsilon_i)\,\dot\xi_i + F_u(\xi_i, \upsilon_i)\,\dot\upsilon_i,
    \quad \dot\xi_1 = \dot x,\ \dot\xi_{2,3} = \dot x + \tfrac h2 \dot k_{1,2},\
    \dot\xi_4 = \dot x + h \dot k_3, \qquad
    \dot x_{k+1} = \dot x + \tfrac h6 (\dot k_1 + 2\dot k_2 + 2\dot k_3 + \dot k_4),

with the tangent :math:`(\dot x, \dot u_k, \dot u_{k+1})` the identity of
:math:`\mathbb R^{n + 2m}` (so :math:`[A_k\ B^0_k\ B^1_k]` is the result) and the inputs of the
stages :math:`\upsilon_1 = u_k`, :math:`\upsilon_{2,3} = \tfrac12(u_k + u_{k+1})`,
:math:`\upsilon_4 = u_{k+1}`; :math:`C_k, D_k` are the output's Jacobians at the nodes. The
vector field, its Jacobians :math:`F_x, F_u` and the output's are C translations of the
model's own jaxprs (``jax.jacfwd``, :mod:`philc._jaxpr_c`), compiled once per model structure
as the trial kernels are (:mod:`philc._ckernel`: same compiler, flags, directory, switch).
The numbers equal JAX's ``jacfwd`` of the step to rounding (the same derivatives, summed in
another order); ``tests/test_ckernel.py`` compares them.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import numpy as np

from . import _ckernel
from ._ctext import Translate, translated
from ._jaxpr_c import PRELUDE

__all__ = ["JacobianKernel", "jacobian_kernel_for", "jacobian_source"]

_STEPS = r"""
#define NT (NX + 2 * NU)
static void philc_stage(const double *xs, const double *us, const double *S, double c0,
                        double c1, const double *p, double *k, double *dk) {
    /* k = f(xs, us); dk = Fx S + Fu U with U = [0, c0 I, c1 I] (NU x NT) */
    double fj[NX * NX + NX * NU];
    philc_f(xs, us, p, k);
    philc_fj(xs, us, p, fj);
    for (int r = 0; r < NX; ++r)
        for (int c = 0; c < NT; ++c) {
            double s = 0.0;
            for (int j = 0; j < NX; ++j) s += fj[r * NX + j] * S[j * NT + c];
            if (c >= NX && c < NX + NU) s += c0 * fj[NX * NX + r * NU + (c - NX)];
            if (c >= NX + NU) s += c1 * fj[NX * NX + r * NU + (c - NX - NU)];
            dk[r * NT + c] = s;
        }
}

void philc_step_jacobians(long long N, double h, const double *p, const double *x,
                          const double *u, double *A, double *B0, double *B1, double *C,
                          double *D) {
    const double hh = 0.5 * h, h6 = h / 6.0;
    double E[NX * NT], S[NX * NT], dk[NX * NT], acc[NX * NT];
    double k[NX], xs[NX], um[NU], gj[NU * NX + NU * NU];
    for (int r = 0; r < NX; ++r)
        for (int c = 0; c < NT; ++c) E[r * NT + c] = (r == c) ? 1.0 : 0.0;
    for (long long n = 0; n < N; ++n) {
        const double *xk = x + n * NX, *u0 = u + n * NU, *u1 = u + (n + 1) * NU;
        for (int i = 0; i < NU; ++i) um[i] = 0.5 * (u0[i] + u1[i]);
        philc_stage(xk, u0, E, 1.0, 0.0, p, k, dk);                  /* stage 1 */
        for (int j = 0; j < NX * NT; ++j) acc[j] = dk[j];
        for (int j = 0; j < NX; ++j) xs[j] = xk[j] + hh * k[j];
        for (int j = 0; j < NX * NT; ++j) S[j] = E[j] + hh * dk[j];
        philc_stage(xs, um, S, 0.5, 0.5, p, k, dk);                  /* stage 2 */
        for (int j = 0; j < NX * NT; ++j) acc[j] += 2.0 * dk[j];
        for (int j = 0; j < NX; ++j) xs[j] = xk[j] + hh * k[j];
        for (int j = 0; j < NX * NT; ++j) S[j] = E[j] + hh * dk[j];
        philc_stage(xs, um, S, 0.5, 0.5, p, k, dk);                  /* stage 3 */
        for (int j = 0; j < NX * NT; ++j) acc[j] += 2.0 * dk[j];
        for (int j = 0; j < NX; ++j) xs[j] = xk[j] + h * k[j];
        for (int j = 0; j < NX * NT; ++j) S[j] = E[j] + h * dk[j];
        philc_stage(xs, u1, S, 0.0, 1.0, p, k, dk);                  /* stage 4 */
        for (int j = 0; j < NX * NT; ++j) acc[j] += dk[j];
        for (int r = 0; r < NX; ++r) {
            for (int c = 0; c < NX; ++c)
                A[(n * NX + r) * NX + c] = E[r * NT + c] + h6 * acc[r * NT + c];
            for (int c = 0; c < NU; ++c) {
                B0[(n * NX + r) * NU + c] = h6 * acc[r * NT + NX + c];
                B1[(n * NX + r) * NU + c] = h6 * acc[r * NT + NX + NU + c];
            }
        }
    }
    for (long long n = 0; n <= N; ++n) {
        philc_gj(x + n * NX, u + n * NU, p, gj);
        for (int j = 0; j < NU * NX; ++j) C[n * NU * NX + j] = gj[j];
        for (int j = 0; j < NU * NU; ++j) D[n * NU * NU + j] = gj[NU * NX + j];
    }
}

"""


def jacobian_source(system: Any) -> tuple[str, np.ndarray]:
    """The C translation unit of ``system``'s step Jacobians and the parameters it reads at
    run time (raises :class:`~philc._jaxpr_c.Unsupported`); one text per model structure, as
    :func:`philc._ckernel.source`."""
    n, m = system.n_states, system.n_inputs

    def build(translate: Translate) -> str:
        f, _ = system._trial_jaxprs()
        jf, jg = system._jacobian_jaxprs()
        parts = [
            translate("philc_f", f, n),
            translate("philc_fj", jf, n * n + n * m),
            translate("philc_gj", jg, m * n + m * m),
        ]
        return "".join(
            [PRELUDE, f"#define NX {n}\n#define NU {m}\n", *(p.source() for p in parts), _STEPS]
        )

    return translated(system, "step-jacobians", build)


class JacobianKernel:
    """A loaded step-Jacobian kernel: ``step_jacobians(x (N + 1, n), u (N + 1, m), dt)``
    -> ``(A, B0, B1, C, D)`` of :class:`philc.linearize.StepJacobians`, GIL released."""

    def __init__(self, path: Path, n_states: int, n_inputs: int, params: np.ndarray) -> None:
        self.path = path
        self._fn = _ckernel.load(path).philc_step_jacobians
        self._fn.restype = None
        pointer = ctypes.POINTER(ctypes.c_double)
        argtypes: list[Any] = [ctypes.c_longlong, ctypes.c_double]
        self._fn.argtypes = argtypes + [pointer] * 8
        self.n_states, self.n_inputs = n_states, n_inputs
        self.params = np.ascontiguousarray(params, dtype=np.float64)
        self.params.setflags(write=False)

    def step_jacobians(self, x: np.ndarray, u: np.ndarray, dt: float) -> tuple[np.ndarray, ...]:
        n, m = self.n_states, self.n_inputs
        x = np.ascontiguousarray(x, dtype=np.float64)
        u = np.ascontiguousarray(u, dtype=np.float64)
        N = u.shape[0] - 1
        out = (
            np.empty((N, n, n)),
            np.empty((N, n, m)),
            np.empty((N, n, m)),
            np.empty((N + 1, m, n)),
            np.empty((N + 1, m, m)),
        )
        ptr = ctypes.POINTER(ctypes.c_double)
        arrays = (self.params, x, u, *out)
        self._fn(N, float(dt), *(a.ctypes.data_as(ptr) for a in arrays))
        return out


def jacobian_kernel_for(system: Any) -> JacobianKernel | None:
    """The compiled step-Jacobian kernel of ``system`` (built on first use, cached on the
    system), or None when the C path is off or unavailable for it (XLA computes them then)."""

    def make(s: Any) -> tuple[str, Any]:
        text, params = jacobian_source(s)
        return text, lambda path: JacobianKernel(path, s.n_states, s.n_inputs, params)

    kernel = _ckernel.cached_kernel(system, "step-jacobians", "step Jacobians", make)
    return kernel if isinstance(kernel, JacobianKernel) else None
