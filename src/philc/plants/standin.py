"""A stand-in for hardware: a MuJoCo model run against the wall clock in another process.

:class:`MujocoStandIn` is a device in the sense of :class:`~philc.plants.RealtimeDevice`: a
spawned process steps the model (with the PD pre-feedback of :class:`~philc.plants.MujocoPlant`)
in lock-step with :func:`time.monotonic`, applying the latest command it has received, held
over each physics step (optionally ``delay`` s late), and publishes the joint angles (with
Gaussian ``noise``) and the state, stamped with the time they hold at. ``exchange`` writes the
command and returns the latest reading through shared memory (a sequence lock, no pipe per
sample); ``jitter`` adds a random latency to every exchange (a slow bus). Use it to try a
device loop, the safety envelope and the fault handling before the real machine.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from ..errors import InvalidArgumentError

__all__ = ["MujocoStandIn"]


def _write(buf: np.ndarray, values: np.ndarray) -> None:
    buf[0] += 1.0  # odd: being written
    buf[1 : 1 + values.size] = values
    buf[0] += 1.0


def _read(buf: np.ndarray, size: int) -> np.ndarray:
    while True:
        seq = buf[0]
        if seq % 2 == 0:
            out = buf[1 : 1 + size].copy()
            if buf[0] == seq:
                return out


def _serve(params: dict) -> None:
    """The stand-in's process: the physics in lock-step with the monotonic clock."""
    import json
    import sys
    from multiprocessing import resource_tracker, shared_memory

    def say(message: dict) -> None:
        sys.stdout.write(json.dumps(message) + "\n")
        sys.stdout.flush()

    try:
        import mujoco

        from ..plants.mujoco_plant import MujocoPlant
        from ..signals import TimeGrid

        m = mujoco.MjModel.from_xml_path(params["model"])
        h = float(params["physics_dt"] or m.opt.timestep)
        plant = MujocoPlant(
            params["model"],
            TimeGrid(L=100 * h, dt=h),
            params["actuators"],
            params["joints"],
            params["KP"],
            params["KD"],
            substeps=1,
            setpoint=params["setpoint"],
            gravity_compensation=params["gravity_compensation"],
            x0=params["x0"],
        )
        shm = shared_memory.SharedMemory(name=params["shm"])
        # the parent owns the segment: this process must not unlink it when it exits
        resource_tracker.unregister(shm._name, "shared_memory")  # type: ignore[attr-defined]  # noqa: SLF001
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
        say({"error": f"{type(exc).__name__}: {exc}"})
        return
    n = plant.n_inputs
    say({"rest_point": plant.rest_point.tolist(), "n": n, "physics_dt": h})
    cmd_buf, out_buf = _views(shm.buf, n)
    rng = np.random.default_rng(params["seed"])
    delay, noise = float(params["delay"]), float(params["noise"])
    pending: list[tuple[float, np.ndarray]] = []
    applied = np.zeros(n)
    parent = params["parent"]
    t0 = time.monotonic()
    step = 0
    try:
        while True:
            due = t0 + step * h
            now = time.monotonic()
            if due > now:  # no spinning: the physics may start a few tens of µs late
                time.sleep(due - now)
            x = plant.state
            y = x[:n] + (rng.normal(0.0, noise, n) if noise > 0 else 0.0)
            _write(out_buf, np.concatenate([[due], y, x]))
            c = _read(cmd_buf, 1 + n)  # [stops, u]
            if c[0] < 0:  # asked to quit
                return
            pending.append((due, c[1:]))
            while pending and pending[0][0] <= due - delay:
                applied = pending.pop(0)[1]
            plant.physics_step(applied)
            step += 1
            if step % 1000 == 0 and os.getppid() != parent:  # the parent died: stop with it
                return
    finally:
        del cmd_buf, out_buf
        shm.close()


def _views(buf: Any, n: int) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN401 - a memoryview
    """The command [seq, stops, u(n)] and the reading [seq, t, y(n), x(2n)] in shared memory."""
    whole = np.ndarray((4 + 4 * n,), dtype=np.float64, buffer=buf)
    return whole[: 2 + n], whole[2 + n :]


class MujocoStandIn:
    """A MuJoCo model as a real-time device (a stand-in for hardware; module docstring).

    Parameters
    ----------
    model : str or Path
        The MJCF file ("paper-arm": the shipped arm).
    actuators, joints, KP, KD, setpoint, gravity_compensation, x0
        As for :class:`~philc.plants.MujocoPlant` (the PD runs inside the stand-in, as it would in a
        drive's firmware).
    physics_dt : float, optional
        The physics step [s] (the model's timestep by default).
    delay : float
        Commands act this long after they are received [s].
    noise : float
        Standard deviation of the Gaussian noise on the measured joint angles.
    jitter : float
        Scale [s] of a random latency (half-normal) added to every exchange.
    seed : int
        Seed of the noise and the jitter.
    start_timeout : float
        How long to wait for the process to start and load the model [s].

    Examples
    --------
    >>> grid = TimeGrid(L=0.2, dt=0.01)
    >>> standin = MujocoStandIn("paper-arm", ["tau1", "tau2"], ["theta1", "theta2"], (20.0, 10.0), (12.0, 3.5))
    >>> device = RealtimeDevice(standin, grid, n_inputs=2)   # the loop a rig would run
    >>> trial = device.run(np.full((grid.n_nodes, 2), 0.5))
    >>> trial.y.shape, bool(np.max(np.abs(trial.y)) > 1e-4)   # the arm moved
    ((21, 2), True)
    >>> standin.close()                                       # ends the physics process
    """

    def __init__(
        self,
        model: object,
        actuators: list,
        joints: list,
        KP: object,
        KD: object,
        *,
        setpoint: object | None = None,
        gravity_compensation: bool = False,
        x0: object | None = None,
        physics_dt: float | None = None,
        delay: float = 0.0,
        noise: float = 0.0,
        jitter: float = 0.0,
        seed: int = 0,
        start_timeout: float = 120.0,
    ) -> None:
        from pathlib import Path

        if str(model) == "paper-arm":
            from .mjcf import paper_arm_mjcf

            model = paper_arm_mjcf()
        path = Path(str(model))
        if not path.is_file():
            raise InvalidArgumentError(f"`model`: no such MJCF file: {path}")
        for name, value in (("delay", delay), ("noise", noise), ("jitter", jitter)):
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise InvalidArgumentError(f"`{name}` must be a number >= 0; got {value!r}")
        n = len(joints)
        params = {
            "model": str(path.resolve()),
            "actuators": list(actuators),
            "joints": list(joints),
            "KP": np.asarray(KP, dtype=float).tolist(),
            "KD": np.asarray(KD, dtype=float).tolist(),
            "setpoint": None if setpoint is None else np.asarray(setpoint, dtype=float).tolist(),
            "gravity_compensation": bool(gravity_compensation),
            "x0": None if x0 is None else np.asarray(x0, dtype=float).tolist(),
            "physics_dt": physics_dt,
            "delay": float(delay),
            "noise": float(noise),
            "seed": int(seed),
        }
        import json
        import select
        import subprocess
        import sys
        from multiprocessing import shared_memory

        self._shm = shared_memory.SharedMemory(create=True, size=8 * (4 + 4 * n))
        self._cmd_buf, self._out_buf = _views(self._shm.buf, n)
        self._cmd_buf[:] = 0.0
        self._out_buf[:] = 0.0
        params.update(shm=self._shm.name, parent=os.getpid())
        # a fresh interpreter (not multiprocessing's spawn, which re-runs the caller's script)
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "philc.plants.standin", json.dumps(params)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            text=True,
        )
        stdout = self._proc.stdout
        assert stdout is not None  # stdout=PIPE
        ready, _, _ = select.select([stdout], [], [], start_timeout)
        line = stdout.readline() if ready else ""
        info = json.loads(line) if line.strip() else {"error": "it exited or did not answer"}
        if "error" in info:
            self.close()
            raise InvalidArgumentError(f"the stand-in could not start: {info['error']}")
        self.n_inputs = n
        self.rest_point = np.asarray(info["rest_point"])
        self.physics_dt = float(info["physics_dt"])
        self._jitter = float(jitter)
        self._rng = np.random.default_rng([int(seed), 1])
        self.stops = 0

    def exchange(self, u: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """Send ``u`` (m,); return the latest reading (t, y, x)."""
        _write(self._cmd_buf, np.concatenate([[self.stops], np.asarray(u, dtype=float)]))
        if self._jitter > 0:
            time.sleep(abs(self._rng.normal(0.0, self._jitter)))
        r = _read(self._out_buf, 1 + 3 * self.n_inputs)
        n = self.n_inputs
        return float(r[0]), r[1 : 1 + n], r[1 + n :]

    def stop(self) -> None:
        """Emergency stop: zero command at once."""
        self.stops += 1
        _write(self._cmd_buf, np.concatenate([[self.stops], np.zeros(self.n_inputs)]))

    def close(self) -> None:
        """Stop the process and free the shared memory."""
        proc = getattr(self, "_proc", None)
        if proc is not None and proc.poll() is None:
            self._cmd_buf[1] = -1.0  # the quit flag, read at the next physics step
            self._cmd_buf[0] = 2.0 * (self._cmd_buf[0] // 2)
            try:
                proc.wait(5.0)
            except Exception:  # noqa: BLE001 - pragma: no cover
                proc.kill()
                proc.wait()
        if proc is not None and proc.stdout is not None:
            proc.stdout.close()
        shm = getattr(self, "_shm", None)
        if shm is not None:
            self._cmd_buf = self._out_buf = None  # type: ignore[assignment]  # closed
            shm.close()
            shm.unlink()
            self._shm = None  # type: ignore[assignment]  # closed

    def __enter__(self) -> MujocoStandIn:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass


if __name__ == "__main__":  # the stand-in's process (started by MujocoStandIn)
    import json
    import sys

    _serve(json.loads(sys.argv[1]))
