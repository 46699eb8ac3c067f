r"""Compiled C trials: the RK4 loop of :mod:`philc.simulation` around C code generated from the
system's own JAX vector field and output map (:mod:`philc._jaxpr_c`).

The source is compiled once per model with the system's C compiler (``$CC``, else ``cc``)
as ``-O2 -ffp-contract=off`` (no fused multiply-adds or reassociation, so the arithmetic is
the jaxpr's) and kept in ``$PHILC_C_KERNELS``, by default ``$XDG_CACHE_HOME/philc/c``
(``~/.cache/philc/c``), under the hash of its text and the compiler's version.
``PHILC_C_KERNELS=0`` turns the C path off (every trial then runs in XLA). A model this path
cannot translate, or a machine without a compiler, also runs in XLA; :func:`status` says which.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
import warnings
from pathlib import Path

import numpy as np

from ._jaxpr_c import PRELUDE, Unsupported, translate
from .errors import PhilcWarning

__all__ = ["ENV", "CKernel", "kernel_for", "status", "kernel_directory"]

ENV = "PHILC_C_KERNELS"
FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fno-math-errno")

_LOOP = r"""
#define NX {nx}
#define NU {nu}
void philc_rollout(long long B, long long N, double h, const double *x0, const double *u,
                   double *x, double *y) {{
    const double hh = 0.5 * h, h6 = h / 6.0;
    double um[NU], xs[NX], k1[NX], k2[NX], k3[NX], k4[NX];
    for (long long b = 0; b < B; ++b) {{
        const double *ub = u + b * (N + 1) * NU;
        double *xb = x + b * (N + 1) * NX, *yb = y + b * (N + 1) * NU;
        for (int i = 0; i < NX; ++i) xb[i] = x0[b * NX + i];
        for (long long k = 0; k < N; ++k) {{
            const double *xk = xb + k * NX, *u0 = ub + k * NU, *u1 = u0 + NU;
            for (int i = 0; i < NU; ++i) um[i] = 0.5 * (u0[i] + u1[i]);
            philc_f(xk, u0, k1);
            for (int i = 0; i < NX; ++i) xs[i] = xk[i] + hh * k1[i];
            philc_f(xs, um, k2);
            for (int i = 0; i < NX; ++i) xs[i] = xk[i] + hh * k2[i];
            philc_f(xs, um, k3);
            for (int i = 0; i < NX; ++i) xs[i] = xk[i] + h * k3[i];
            philc_f(xs, u1, k4);
            for (int i = 0; i < NX; ++i)
                xb[(k + 1) * NX + i] = xk[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }}
        for (long long k = 0; k <= N; ++k) philc_g(xb + k * NX, ub + k * NU, yb + k * NU);
    }}
}}
"""

_lock = threading.Lock()
_loaded: dict[Path, ctypes.CDLL] = {}


def kernel_directory() -> Path | None:
    """Where compiled kernels are kept; None when ``PHILC_C_KERNELS=0``."""
    given = os.environ.get(ENV, "")
    if given == "0":
        return None
    if given:
        return Path(given).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "philc" / "c"


def _compiler() -> str | None:
    cc = os.environ.get("CC") or "cc"
    return shutil.which(cc) or shutil.which("gcc")


def source(system) -> str:  # noqa: ANN001
    """The C translation unit of ``system``'s trial (raises :class:`Unsupported`)."""
    import jax
    import jax.numpy as jnp

    x = jnp.zeros(system.n_states)
    u = jnp.zeros(system.n_inputs)
    f = translate("philc_f", jax.make_jaxpr(system.dynamics)(x, u), system.n_states)
    g = translate("philc_g", jax.make_jaxpr(system.output)(x, u), system.n_inputs)
    return PRELUDE + f + g + _LOOP.format(nx=system.n_states, nu=system.n_inputs)


def _build(text: str, cc: str, directory: Path) -> Path:
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    digest = hashlib.sha256("\0".join([text, version, *FLAGS]).encode()).hexdigest()[:32]
    target = directory / f"{digest}.so"
    if target.exists():
        return target
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        src = Path(tmp) / "kernel.c"
        src.write_text(text)
        out = Path(tmp) / "kernel.so"
        done = subprocess.run(
            [cc, *FLAGS, "-o", str(out), str(src), "-lm"], capture_output=True, text=True
        )
        if done.returncode != 0:
            raise Unsupported(f"{cc} failed: {done.stderr.strip()[:2000]}")
        os.replace(out, target)  # atomic: concurrent builders of one model agree
    return target


class CKernel:
    """A loaded kernel: ``rollout(x0 (B, n), u (B, N + 1, m), dt) -> (x, y)``, GIL released."""

    def __init__(self, path: Path, n_states: int, n_inputs: int) -> None:
        with _lock:
            if path not in _loaded:
                _loaded[path] = ctypes.CDLL(str(path))
            lib = _loaded[path]
        self.path = path
        self._fn = lib.philc_rollout
        self._fn.restype = None
        pointer = ctypes.POINTER(ctypes.c_double)
        self._fn.argtypes = [ctypes.c_longlong, ctypes.c_longlong, ctypes.c_double] + [pointer] * 4
        self.n_states, self.n_inputs = n_states, n_inputs

    def rollout(self, x0: np.ndarray, u: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        x0 = np.ascontiguousarray(x0, dtype=np.float64)
        u = np.ascontiguousarray(u, dtype=np.float64)
        B, n_nodes, _ = u.shape
        x = np.empty((B, n_nodes, self.n_states))
        y = np.empty((B, n_nodes, self.n_inputs))
        ptr = ctypes.POINTER(ctypes.c_double)
        self._fn(B, n_nodes - 1, float(dt), *(a.ctypes.data_as(ptr) for a in (x0, u, x, y)))
        return x, y


def kernel_for(system) -> CKernel | None:  # noqa: ANN001
    """The compiled kernel of ``system`` (built on first use, cached on the system), or None
    when the C path is off or unavailable for it (:func:`status` says why)."""
    directory = kernel_directory()
    if directory is None:
        return None
    key = ("c-kernel", str(directory))
    cache = system._cache
    if key not in cache:
        cache[key] = _make(system, directory)
    kernel = cache[key]
    return kernel if isinstance(kernel, CKernel) else None


def _make(system, directory: Path) -> CKernel | str:  # noqa: ANN001
    cc = _compiler()
    if cc is None:
        return "no C compiler found ($CC, cc or gcc)"
    try:
        text = source(system)
    except Unsupported as why:
        return f"not translatable to C ({why})"
    try:
        path = _build(text, cc, directory)
    except (Unsupported, OSError, subprocess.SubprocessError) as why:
        warnings.warn(
            f"philc: compiling {system.name}'s trial in C failed, so it runs in XLA: {why}",
            PhilcWarning,
            stacklevel=3,
        )
        return f"compilation failed ({why})"
    return CKernel(path, system.n_states, system.n_inputs)


def status(system) -> str:  # noqa: ANN001
    """``"C"`` when ``system``'s trials run as compiled C, else ``"XLA: <reason>"``."""
    if kernel_for(system) is not None:
        return "C"
    directory = kernel_directory()
    if directory is None:
        return f"XLA: {ENV}=0"
    return f"XLA: {system._cache[('c-kernel', str(directory))]}"
