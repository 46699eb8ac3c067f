r"""Compiled C trials: the RK4 loop of :mod:`philc.simulation` around C code generated from the
system's own JAX vector field and output map (:mod:`philc._jaxpr_c`).

The source is compiled once per model with the system's C compiler (``$CC``, else ``cc``)
as ``-O2 -ffp-contract=off`` (no fused multiply-adds or reassociation: the arithmetic is that
of the translation, in the jaxpr's order) and kept in ``$PHILC_C_KERNELS``, by default ``$XDG_CACHE_HOME/philc/c``
(``~/.cache/philc/c``), under the hash of its text and the compiler's version, capped at
256 MiB (the least recently used kernels go first; deleting the directory is always safe; an
unwritable one means a temporary directory per process, with a warning).
``PHILC_C_KERNELS=0`` turns the C path off (every trial then runs in XLA). A model this path
cannot translate, or a machine without a compiler, also runs in XLA; :func:`status` says which.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ._ctext import Translate, translated
from ._jaxpr_c import PRELUDE, Unsupported
from ._structural import enabled
from .errors import PhilcWarning

__all__ = ["ENV", "CKernel", "kernel_for", "status", "kernel_directory"]

ENV = "PHILC_C_KERNELS"
FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fno-math-errno")
MAX_BYTES = 256 << 20  # the kernel directory's cap; least recently used kernels go first

_TRIALS = r"""
static void philc_trials{w}(long long N, double h, const double *p, const double *x0,
                          const double *u, double *x, double *y) {{
    /* {w} consecutive trials of the batch, stepped together through philc_f{fw} */
    const double hh = 0.5 * h, h6 = h / 6.0;
    double xk[{w} * NX], u0[{w} * NU], u1[{w} * NU], um[{w} * NU];
    double xs[{w} * NX], k1[{w} * NX], k2[{w} * NX], k3[{w} * NX], k4[{w} * NX];
    for (int l = 0; l < {w}; ++l)
        for (int i = 0; i < NX; ++i) x[l * (N + 1) * NX + i] = xk[l * NX + i] = x0[l * NX + i];
    for (long long k = 0; k < N; ++k) {{
        for (int l = 0; l < {w}; ++l)
            for (int i = 0; i < NU; ++i) {{
                u0[l * NU + i] = u[(l * (N + 1) + k) * NU + i];
                u1[l * NU + i] = u[(l * (N + 1) + k + 1) * NU + i];
                um[l * NU + i] = 0.5 * (u0[l * NU + i] + u1[l * NU + i]);
            }}
        philc_f{fw}(xk, u0, p, k1);
        for (int l = 0; l < {w}; ++l)  /* the output at node k: independent of the stages */
            philc_g(xk + l * NX, u0 + l * NU, p, y + (l * (N + 1) + k) * NU);
        for (int j = 0; j < {w} * NX; ++j) xs[j] = xk[j] + hh * k1[j];
        philc_f{fw}(xs, um, p, k2);
        for (int j = 0; j < {w} * NX; ++j) xs[j] = xk[j] + hh * k2[j];
        philc_f{fw}(xs, um, p, k3);
        for (int j = 0; j < {w} * NX; ++j) xs[j] = xk[j] + h * k3[j];
        philc_f{fw}(xs, u1, p, k4);
        for (int j = 0; j < {w} * NX; ++j)
            xk[j] = xk[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        for (int l = 0; l < {w}; ++l)
            for (int i = 0; i < NX; ++i) x[(l * (N + 1) + k + 1) * NX + i] = xk[l * NX + i];
    }}
    for (int l = 0; l < {w}; ++l)
        philc_g(xk + l * NX, u + (l * (N + 1) + N) * NU, p, y + (l * (N + 1) + N) * NU);
}}
"""

_ROLLOUT = r"""
void philc_rollout(long long B, long long N, double h, const double *p, const double *x0,
                   const double *u, double *x, double *y) {{
    long long b = 0;
    for (; b + {w} <= B; b += {w})
        philc_trials{w}(N, h, p, x0 + b * NX, u + b * (N + 1) * NU, x + b * (N + 1) * NX,
                        y + b * (N + 1) * NU);
    for (; b < B; ++b)
        philc_trials1(N, h, p, x0 + b * NX, u + b * (N + 1) * NU, x + b * (N + 1) * NX,
                      y + b * (N + 1) * NU);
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


def lanes_for(n_statements: int) -> int:
    """Trials a batch steps together: more help a short vector field (whose single trial
    waits on its chain of operations), none a long one (already enough independent work;
    more lanes only spill registers). Thresholds from the W scan of
    ``benchmarks/bench_batch.py``."""
    return 4 if n_statements <= 600 else 2 if n_statements <= 1000 else 1


def source(system) -> tuple[str, int, np.ndarray]:  # noqa: ANN001
    """The C translation unit of ``system``'s trial, the trials its batches step together and
    the parameters the unit reads at run time (raises :class:`Unsupported`).

    One trial is the RK4 loop around ``philc_f`` (the vector field); a batch steps W trials
    at a time through ``philc_fW``, the same statements written W times side by side, so
    that the processor overlaps W independent chains of operations (a single trial is bound
    by the latency of its chain); each trial's arithmetic is the same either way.

    The text is the model's *structure*: its float constants other than 0 and 1 (masses,
    lengths, gains, friction, setpoint, … and the numbers of its formulas) are the parameter
    vector, passed at every call (:func:`philc._jaxpr_c.translate`). Plants that differ only
    in those numbers share one text, so one compiled kernel (its hash names the file).
    """

    def build(translate: Translate) -> tuple[str, int]:
        jf, jg = _jaxprs(system)
        f = translate("philc_f", jf, system.n_states)
        g = translate("philc_g", jg, system.n_inputs)
        w = lanes_for(len(f.statements))
        text = "".join(
            [
                PRELUDE,
                f"#define NX {system.n_states}\n#define NU {system.n_inputs}\n",
                f.source(),
                f.source(lanes=w) if w > 1 else "",
                g.source(),
                _TRIALS.format(w=1, fw=""),
                _TRIALS.format(w=w, fw=w) if w > 1 else "",
                _ROLLOUT.format(w=w),
            ]
        )
        return text, w

    (text, w), params = translated(system, "trial", build)
    return text, w, params


def _jaxprs(system: Any) -> tuple[Any, Any]:
    """The closed jaxprs of ``system``'s vector field and output: its structure's, traced once,
    when it shares one (with parameters on), else its own."""
    shared = getattr(system, "_trial_jaxprs", None)
    if shared is not None and enabled():
        return shared()
    import jax
    import jax.numpy as jnp

    x, u = jnp.zeros(system.n_states), jnp.zeros(system.n_inputs)
    return jax.make_jaxpr(system.dynamics)(x, u), jax.make_jaxpr(system.output)(x, u)


@functools.cache
def _version(cc: str) -> str:
    return subprocess.run([cc, "--version"], capture_output=True, text=True).stdout


def _writable(directory: Path) -> Path:
    """``directory`` when it can hold kernels, else a temporary one for this process."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        if os.access(directory, os.W_OK | os.X_OK):
            return directory
    except OSError:
        pass
    return _scratch()


@functools.cache
def _scratch() -> Path:
    path = Path(tempfile.mkdtemp(prefix="philc-c-"))
    warnings.warn(
        f"philc: the C kernel directory cannot be written; kernels are compiled into {path} "
        f"for this process only. Set {ENV} to a writable directory (or {ENV}=0 for XLA).",
        PhilcWarning,
        stacklevel=4,
    )
    return path


def _build(text: str, cc: str, directory: Path) -> Path:
    digest = hashlib.sha256("\0".join([text, _version(cc), *FLAGS]).encode()).hexdigest()[:32]
    target = directory / f"{digest}.so"
    if target.exists():
        with contextlib.suppress(OSError):
            os.utime(target)  # recently used: kept by the size cap
        return target
    place = _writable(directory)
    target = place / f"{digest}.so"
    if target.exists():
        return target
    with tempfile.TemporaryDirectory(dir=place) as tmp:
        src = Path(tmp) / "kernel.c"
        src.write_text(text)
        out = Path(tmp) / "kernel.so"
        done = subprocess.run(
            [cc, *FLAGS, "-o", str(out), str(src), "-lm"], capture_output=True, text=True
        )
        if done.returncode != 0:
            raise Unsupported(f"{cc} failed: {done.stderr.strip()[:2000]}")
        os.replace(out, target)  # atomic: concurrent builders of one model agree
    _evict(place, keep=target)
    return target


def _evict(directory: Path, keep: Path) -> None:
    """Delete the least recently used kernels beyond :data:`MAX_BYTES` (and temporary
    directories an interrupted compilation left more than an hour ago)."""
    now = time.time()
    kernels = []
    for entry in directory.iterdir():
        try:
            info = entry.stat()
        except OSError:
            continue
        if entry.suffix == ".so":
            kernels.append((info.st_mtime, info.st_size, entry))
        elif entry.is_dir() and entry.name.startswith("tmp") and now - info.st_mtime > 3600:
            shutil.rmtree(entry, ignore_errors=True)
    total = sum(size for _, size, _ in kernels)
    for _, size, entry in sorted(kernels):
        if total <= MAX_BYTES:
            break
        if entry != keep:
            with contextlib.suppress(OSError):
                entry.unlink()  # a process that loaded it keeps its mapping
                total -= size


def load(path: Path) -> ctypes.CDLL:
    """The shared library at ``path``, loaded once per process."""
    with _lock:
        if path not in _loaded:
            _loaded[path] = ctypes.CDLL(str(path))
        return _loaded[path]


class CKernel:
    """A loaded kernel: ``rollout(x0 (B, n), u (B, N + 1, m), dt) -> (x, y)``, GIL released;
    a batch steps ``lanes`` trials at a time."""

    def __init__(
        self, path: Path, n_states: int, n_inputs: int, lanes: int, params: np.ndarray
    ) -> None:
        lib = load(path)
        self.path = path
        self._fn = lib.philc_rollout
        self._fn.restype = None
        pointer = ctypes.POINTER(ctypes.c_double)
        argtypes: list[Any] = [ctypes.c_longlong, ctypes.c_longlong, ctypes.c_double]
        self._fn.argtypes = argtypes + [pointer] * 5
        self.n_states, self.n_inputs, self.lanes = n_states, n_inputs, lanes
        self.params = np.ascontiguousarray(params, dtype=np.float64)
        self.params.setflags(write=False)

    def rollout(self, x0: np.ndarray, u: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        x0 = np.ascontiguousarray(x0, dtype=np.float64)
        u = np.ascontiguousarray(u, dtype=np.float64)
        B, n_nodes, _ = u.shape
        x = np.empty((B, n_nodes, self.n_states))
        y = np.empty((B, n_nodes, self.n_inputs))
        ptr = ctypes.POINTER(ctypes.c_double)
        arrays = (self.params, x0, u, x, y)
        self._fn(B, n_nodes - 1, float(dt), *(a.ctypes.data_as(ptr) for a in arrays))
        return x, y


def kernel_for(system) -> CKernel | None:  # noqa: ANN001
    """The compiled kernel of ``system`` (built on first use, cached on the system), or None
    when the C path is off or unavailable for it (:func:`status` says why)."""

    def make(s: Any) -> tuple[str, Callable[[Path], CKernel]]:
        text, lanes, params = source(s)
        return text, lambda path: CKernel(path, s.n_states, s.n_inputs, lanes, params)

    kernel = cached_kernel(system, "c-kernel", "trial", make)
    return kernel if isinstance(kernel, CKernel) else None


def _key() -> tuple[str, str] | None:
    """What the kernel directory is made of (read at every trial: no Path built)."""
    given = os.environ.get(ENV, "")
    return None if given == "0" else (given, os.environ.get("XDG_CACHE_HOME", ""))


def cached_kernel(
    system: Any, label: str, what: str, make: Callable[[Any], tuple[str, Callable[[Path], Any]]]
) -> Any:
    """The kernel ``label`` of ``system``, built on first use and cached on the system: None
    when the C path is off, else the loaded kernel or why there is none (a string).

    ``make(system)`` gives the C text and a function that loads the compiled file; a text
    the translator refuses, a translator bug or a failed compilation leave ``what`` (e.g.
    "trial") to XLA, the latter two with a warning.
    """
    key = _key()
    if key is None:
        return None
    cache = system._cache
    full = (label, *key)
    if full not in cache:
        cache[full] = _make(system, what, make)
    return cache[full]


def _make(system: Any, what: str, make: Callable[[Any], tuple[str, Callable[[Path], Any]]]) -> Any:
    cc = _compiler()
    directory = kernel_directory()
    if cc is None or directory is None:
        return "no C compiler found ($CC, cc or gcc)"
    try:
        text, load_kernel = make(system)
    except Unsupported as why:
        return f"not translatable to C ({why})"
    except Exception as why:  # noqa: BLE001 - a translator bug must not stop what XLA can run
        warnings.warn(
            f"philc: translating {system.name}'s {what} to C raised {type(why).__name__}: {why}; "
            f"it runs in XLA (please report this with the model)",
            PhilcWarning,
            stacklevel=4,
        )
        return f"translation failed ({type(why).__name__}: {why})"
    try:
        return load_kernel(_build(text, cc, directory))
    except (Unsupported, OSError, subprocess.SubprocessError) as why:
        warnings.warn(
            f"philc: compiling {system.name}'s {what} in C failed, so it runs in XLA: {why}",
            PhilcWarning,
            stacklevel=4,
        )
        return f"compilation failed ({why})"


def status(system) -> str:  # noqa: ANN001
    """``"C"`` when ``system``'s trials run as compiled C, else ``"XLA: <reason>"``."""
    if kernel_for(system) is not None:
        return "C"
    key = _key()
    if key is None:
        return f"XLA: {ENV}=0"
    return f"XLA: {system._cache[('c-kernel', *key)]}"
