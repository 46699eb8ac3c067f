"""``--watch``: the live view in its own process beside a run, resume or sweep.

The view is a separate interpreter (``python -m philc watch DIR --wait-for …``), so the work
does not share its interpreter, its GIL or its event loop with the server: it does not know it
is watched; it runs at a lower priority (``nice`` +10) and so takes only CPU the work leaves.
The port is checked before the work starts, so a port in use fails at once.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

from .server import WatchError, free_port

__all__ = ["watching"]

#: How long the view waits for the work to create its directory.
WAIT_S = 600.0
#: The view's scheduling priority below the work's (``nice``): it takes only idle CPU.
NICE = 10


def _check_free(host: str, port: int) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            raise WatchError(
                f"--watch: port {port} on {host} is in use; give another port (--watch PORT)"
            ) from None


def _lower_priority() -> None:
    """In the view's process: yield the CPU to the work (nice +10)."""
    os.nice(NICE)


@contextlib.contextmanager
def watching(directory: Path, port: int, host: str = "127.0.0.1") -> Iterator[str]:
    """Serve the view of ``directory`` on ``host:port`` (0: a free port) while the block runs;
    yields the URL (also printed on stderr)."""
    try:
        import bokeh  # noqa: F401
    except ImportError:
        raise WatchError("--watch needs Bokeh: pip install 'philc[watch]'") from None
    port = free_port(host) if port == 0 else port
    _check_free(host, port)
    cmd = [
        sys.executable,
        "-m",
        "philc",
        "watch",
        str(directory),
        "--port",
        str(port),
        "--host",
        host,
        "--wait-for",
        str(WAIT_S),
    ]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=_lower_priority if hasattr(os, "nice") else None,  # noqa: PLW1509
    )
    url = f"http://{host}:{port}/"
    print(
        f"philc: live view at {url} while this runs (afterwards: philc watch {directory})",
        file=sys.stderr,
    )
    try:
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
