"""Shared programs traced once per *machine*: their lowered form kept on disk (``jax.export``).

JAX's persistent compilation cache (:mod:`philc.compile_cache`) saves the XLA compilation of a
program, not the tracing and lowering that come before it; for the programs philc derives from
a Hamiltonian (the rest point's Newton steps, the step Jacobians of norm-optimal ILC, the
model's adjoint) tracing costs more than compiling: 0.5-2 s each on the two-link arm, paid by
every new process (each sweep worker, each ``philc run``). :func:`persistent` serialises a
program once it is traced (:func:`jax.export.export`, StableHLO with its input and output
trees) to ``<compilation cache>/philc-programs/<key>.jaxexport``; a later process reads it and
calls it, so only its compilation remains, which the compilation cache then serves. A program
is called through its exported form whether it was traced here or read from disk, so its
results do not depend on which happened (tests compare them bit for bit).

A file's key is the SHA-256 of what the program depends on: the caller's key (the Hamiltonian's
skeleton and the name of the derived map, :meth:`PortHamiltonianSystem._program`), the shapes,
dtypes and tree of the arguments, JAX's and jaxlib's versions, whether 64-bit floats are on,
the backend (cpu, gpu) and the source text of philc itself (an edited philc traces afresh).
The store is used only while JAX's persistent cache is (``philc`` commands and sweep workers
turn it on; ``PHILC_COMPILATION_CACHE=0`` turns both off), holds at most :data:`MAX_FILES`
programs (the oldest go first), and deleting it is always safe. A program that cannot be exported (a host
callback, say) is compiled by ``jax.jit`` as before.
"""

from __future__ import annotations

import hashlib
import os
import threading
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any

import jax

__all__ = ["persistent", "program_directory", "MAX_FILES"]

#: Programs kept on disk before the least recently written go.
MAX_FILES = 2000
_SUFFIX = ".jaxexport"
_lock = threading.Lock()


def program_directory() -> Path | None:
    """Where exported programs are kept: ``philc-programs`` in JAX's persistent compilation
    cache while one is on, else None (nothing is kept)."""
    from .compile_cache import ENV, active_compilation_cache

    if os.environ.get(ENV) == "0":
        return None
    cache = active_compilation_cache()
    return None if cache is None else cache / "philc-programs"


@lru_cache(maxsize=1)
def _code_digest() -> str:
    """SHA-256 of philc's own source files (a program is philc's code on a skeleton)."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _signature(args: tuple) -> tuple:
    """What a traced program depends on in its arguments: their tree, shapes and dtypes (a
    Python scalar is weakly typed: its type, not its value); hashable and cheap (every call)."""
    leaves, tree = jax.tree_util.tree_flatten(args)
    return tree, tuple(
        (leaf.shape, leaf.dtype.str) if hasattr(leaf, "dtype") else type(leaf).__name__
        for leaf in leaves
    )


def _file_key(key: str, signature: tuple) -> str:
    import jaxlib

    h = hashlib.sha256()
    for part in (
        "philc-program-1",
        jax.__version__,
        getattr(jaxlib, "__version__", "?"),
        str(bool(jax.config.read("jax_enable_x64"))),
        jax.default_backend(),  # exported for one platform: a GPU process traces its own
        _code_digest(),
        key,
        f"{signature[0]}|{signature[1]}",
    ):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


def _load(path: Path) -> Any | None:
    from jax import export

    try:
        return export.deserialize(bytearray(path.read_bytes()))
    except FileNotFoundError:
        return None
    except Exception:  # noqa: BLE001 - a torn or foreign file: trace afresh
        path.unlink(missing_ok=True)
        return None


def _save(path: Path, data: bytes) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
        tmp.write_bytes(data)
        os.replace(tmp, path)
        files = sorted(path.parent.glob(f"*{_SUFFIX}"), key=lambda p: p.stat().st_mtime)
        for old in files[: max(0, len(files) - MAX_FILES)]:
            old.unlink(missing_ok=True)
    except OSError:  # a read-only or full cache: the program is still used, just not kept
        pass


def _build(run: Callable[..., Any], key: str, args: tuple, sig: tuple) -> Callable[..., Any]:
    """The program for these arguments' signature: read from disk, or traced, exported and
    written; ``jax.jit(run)`` where nothing can be kept."""
    folder = program_directory()
    if folder is None:
        return jax.jit(run)
    from jax import export

    path = folder / f"{_file_key(key, sig)}{_SUFFIX}"
    exported = _load(path)
    if exported is None:
        try:
            exported = export.export(jax.jit(run))(*args)
            data = exported.serialize()
        except Exception:  # noqa: BLE001 - not exportable (callbacks, ...): as before
            return jax.jit(run)
        _save(path, bytes(data))
    return jax.jit(exported.call)


def persistent(run: Callable[..., Any], key: str) -> Callable[..., Any]:
    """``jax.jit(run)`` whose traced and lowered form is kept on disk (module docstring).

    Parameters
    ----------
    run : callable
        A function of arrays (pytrees of arrays) whose result depends only on ``key``, on the
        shapes and dtypes of its arguments and on philc's code.
    key : str
        Names what ``run`` computes (e.g. a Hamiltonian skeleton's key and a derived map).
    """
    programs: dict[tuple, Callable[..., Any]] = {}

    def call(*args: Any) -> Any:
        sig = _signature(args)
        program = programs.get(sig)
        if program is None:
            with _lock:
                program = programs.get(sig)
                if program is None:
                    program = _build(run, key, args, sig)
                    programs[sig] = program
        return program(*args)

    return call
