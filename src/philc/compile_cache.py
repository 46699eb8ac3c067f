r"""JAX's persistent compilation cache, so that a model is compiled once per machine, not once
per run.

Every run builds its plant, cost and law afresh, and JAX compiles the trial, its linearisation
and the law's updates for that build (1-3 s on the two-link arm, most of a short run). With the
persistent cache (:doc:`jax:persistent_compilation_cache`) a program with the same XLA text and
flags is read from disk instead: ``philc compare`` compiles the arm's trial once for its nine
laws, a sweep's workers share their compilations, and a second ``philc run`` of a configuration
starts at once. The executables are the ones XLA would have built, so results are identical.

The ``philc`` commands call :func:`enable_compilation_cache` before their first compilation;
Python users may call it themselves. It changes nothing when

* ``PHILC_COMPILATION_CACHE=0`` is set (no cache), or
* JAX already has a cache directory (``JAX_COMPILATION_CACHE_DIR`` or
  ``jax.config.update("jax_compilation_cache_dir", ...)``): yours is kept and used.

The directory is ``PHILC_COMPILATION_CACHE`` when it names one, else
``$XDG_CACHE_HOME/philc/jax`` (``~/.cache/philc/jax``). Programs that compile in under
``JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS`` (philc: 0.05 s, JAX's own default 1 s) are not
stored, and the cache is capped at ``JAX_COMPILATION_CACHE_MAX_SIZE`` bytes (philc: 1 GiB, the
least recently used entries go first; JAX needs ``filelock`` for that) unless you set those
variables. Its ``philc-programs`` folder keeps the programs philc traces from a Hamiltonian,
exported (``philc._program_cache``), so that a new process neither traces nor compiles
them; the same switches apply. Deleting the directory is always safe. Worker processes of sweeps and parallel
studies get the same settings
(:func:`worker_environment`).
"""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path

from .errors import InvalidArgumentError, PhilcWarning

__all__ = [
    "enable_compilation_cache",
    "active_compilation_cache",
    "default_cache_directory",
    "worker_cache",
    "worker_environment",
]

ENV = "PHILC_COMPILATION_CACHE"
MIN_COMPILE_TIME_SECS = 0.05
MAX_SIZE_BYTES = 1 << 30


def default_cache_directory() -> Path:
    """``PHILC_COMPILATION_CACHE`` if it names a directory, else ``$XDG_CACHE_HOME/philc/jax``."""
    given = os.environ.get(ENV, "")
    if given and given != "0":
        return Path(given).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "philc" / "jax"


def active_compilation_cache() -> Path | None:
    """The directory JAX's persistent cache uses in this process, or None (without importing
    JAX: before JAX is loaded, the ``JAX_COMPILATION_CACHE_DIR`` it will read)."""
    if "jax" not in sys.modules:
        current: str | None = os.environ.get("JAX_COMPILATION_CACHE_DIR")
    else:
        import jax

        current = getattr(jax.config, "jax_compilation_cache_dir", None)
    return Path(current) if current else None


def enable_compilation_cache(directory: str | Path | None = None) -> Path | None:
    """Turn on JAX's persistent compilation cache unless the user chose otherwise.

    Parameters
    ----------
    directory : path, optional
        Where to keep it; default :func:`default_cache_directory`.

    Returns
    -------
    Path or None
        The cache directory in use, or None when the cache is off (``PHILC_COMPILATION_CACHE=0``,
        or the directory cannot be created: a :class:`~philc.errors.PhilcWarning` says why).

    Examples
    --------
    >>> import philc.compile_cache
    >>> path = enable_compilation_cache()         # ~/.cache/philc/jax unless you chose another
    >>> path == philc.compile_cache.active_compilation_cache()
    True
    """
    if os.environ.get(ENV) == "0":
        return None
    existing = active_compilation_cache()
    if existing is not None:
        return existing
    path = Path(directory).expanduser() if directory is not None else default_cache_directory()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        warnings.warn(
            f"philc: no compilation cache ({path}: {exc.strerror or exc}); every run compiles "
            f"afresh. Set {ENV} to a writable directory, or {ENV}=0 to silence this.",
            PhilcWarning,
            stacklevel=2,
        )
        return None
    if "jax" not in sys.modules:  # JAX reads its own variables when it loads
        for name, value in worker_environment(path).items():
            os.environ.setdefault(name, value)  # a variable the user set is kept
        return path
    import jax

    jax.config.update("jax_compilation_cache_dir", str(path))
    try:  # JAX decides once whether a cache is used: forget a "no" from an earlier compile
        from jax.experimental.compilation_cache import compilation_cache

        compilation_cache.reset_cache()
    except (ImportError, AttributeError):  # pragma: no cover - older layouts
        pass
    if "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS" not in os.environ:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_TIME_SECS)
    if "JAX_COMPILATION_CACHE_MAX_SIZE" not in os.environ and _can_cap():
        jax.config.update("jax_compilation_cache_max_size", MAX_SIZE_BYTES)
    return path


def _can_cap() -> bool:
    """JAX evicts entries only with ``filelock`` (a cap without it disables the cache)."""
    import importlib.util

    return importlib.util.find_spec("filelock") is not None  # a dependency of philc


def worker_environment(cache: str | Path) -> dict[str, str]:
    """Environment variables that give a spawned worker process the same cache settings."""
    if not isinstance(cache, (str, Path)) or not str(cache):
        raise InvalidArgumentError(
            f"`cache` must be a directory (a path); got {cache!r} (for no cache, give the "
            f"workers {ENV}=0 instead)"
        )
    env = {
        "JAX_COMPILATION_CACHE_DIR": str(cache),
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": os.environ.get(
            "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", str(MIN_COMPILE_TIME_SECS)
        ),
    }
    if _can_cap():
        env["JAX_COMPILATION_CACHE_MAX_SIZE"] = os.environ.get(
            "JAX_COMPILATION_CACHE_MAX_SIZE", str(MAX_SIZE_BYTES)
        )
    return env


def worker_cache(fallback: Path | None) -> Path | None:
    """The cache directory for worker processes: this process's, else ``fallback``; None when
    ``PHILC_COMPILATION_CACHE=0``."""
    if os.environ.get(ENV) == "0":
        return None
    return active_compilation_cache() or fallback
