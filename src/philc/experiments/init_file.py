r"""``philc init MODEL``'s file: its TOML text, the proof on the model, and writing it.

The robot is read by :func:`philc.experiments.init_robot.inspect_model` (channels, gains,
setpoint, grid, reference); this module turns a :class:`~philc.experiments.init_robot.RobotInit`
into the TOML ``philc run`` learns with (every number commented with where it came from),
checks it on the model before writing it (:func:`prove`,
:mod:`philc.experiments.init_check`), and writes it (:func:`write_init`). With
``model_law``, the MJCF is also the law's model (``model-curvature``, :func:`model_law_lines`),
unless it has dry friction: its derivative across the stiction band is not the plant's, and the
file keeps L-BFGS on measured gradients (measured on the zoo arms with friction in the model).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InvalidArgumentError
from .init_robot import (
    BALL,
    L_DEFAULT,
    PROBE_FRICTION,
    REACH,
    RobotInit,
    inspect_model,
    wait_ball,
)

__all__ = ["init_config", "model_law_lines", "write_init", "prove", "ATTEMPTS", "SMALLEST_REACH"]


def _fmt(values: np.ndarray, digits: int = 6) -> str:
    return "[" + ", ".join(f"{float(v):.{digits}g}" for v in values) + "]"


def init_config(
    init: RobotInit, name: str | None = None, standin: bool = False, model: bool = False
) -> str:
    """The TOML text of the first run, every number commented with where it came from; with
    ``standin``, the same robot as a real-time device (:class:`philc.MujocoStandIn`); with
    ``model``, the MJCF is also the law's model (:func:`model_law_lines`)."""
    n = len(init.joints)
    name = name or Path(init.file).stem
    lim = [
        f"{j}: [{lo:.4g}, {hi:.4g}]" if np.isfinite(lo) else f"{j}: unlimited"
        for j, (lo, hi) in zip(init.joints, init.ranges, strict=True)
    ]
    forces = [
        f"{j}: ±{max(abs(lo), abs(hi)):.4g}" if np.isfinite(lo) else f"{j}: none"
        for j, (lo, hi) in zip(init.joints, init.force_limits, strict=True)
    ]
    zeros = "[" + ", ".join(["0.0"] * n) + "]"
    out = [
        f"# Written by `philc init {init.source}`: a first run for this robot. Every number says",
        "# where it came from; edit freely (docs/config.md has every key).",
        f"# Joint ranges: {'; '.join(lim)}",
        f"# Force limits: {'; '.join(forces)}",
    ]
    if init.skipped:
        out.append(f"# Skipped: {'; '.join(init.skipped)}")
    servo = sum(g.startswith("position servo") for g in init.gains_from)
    origin = f"{servo} from the model's servos, {n - servo} by the rule; per joint above"
    gains = [f"#   {j}: {g}" for j, g in zip(init.joints, init.gains_from, strict=True)]
    gains += [
        f"KP = {_fmt(init.KP)}   # {origin}",
        f"KD = {_fmt(init.KD)}   # {origin}",
        f"setpoint = {_fmt(init.setpoint)}   # {init.setpoint_from}",
        f"gravity_compensation = {'true' if init.gravity else 'false'}"
        + ("   # the model has gravity" if init.gravity else "   # the model has no gravity"),
    ]
    out += [f'name = "{name}"', "", "[plant]"]
    if standin:
        out += [
            'model = "device"',
            'factory = "philc.plants.standin:MujocoStandIn"   # the model run against the wall '
            "clock in another process: a rehearsal of the rig (docs/hardware.md)",
            f"channels = {_quoted([str(j) for j in init.joints])}",
            "",
            "[plant.args]                # the stand-in's arguments; its PD runs inside it, as "
            "in a drive's firmware",
            f'model = "{init.source}"',
            f"actuators = {_quoted(init.actuators)}   # the model's joint actuators, one per joint",
            f"joints = {_quoted(init.joints)}   # the hinge/slide joints they drive",
            f"physics_dt = {init.dt / init.substeps:g}   # dt / substeps: the step the PD loop "
            "is stable on",
            *gains,
            "",
            "[device]",
            "retries = 1                 # a device fault: stop(), wait, the trial once more",
        ]
    else:
        out += [
            'model = "mujoco"',
            f'file = "{init.source}"',
            f"actuators = {_quoted(init.actuators)}   # the model's joint actuators, one per joint",
            f"joints = {_quoted(init.joints)}   # the hinge/slide joints they drive",
            f"substeps = {init.substeps}              # physics steps per grid step: the fewest "
            "at which the PD loop released from 5 % of each range decays in the model's integrator",
            "",
            "[feedback]",
            *gains,
        ]
    out += [
        "",
        "[cost.tracking.waypoints]",
        f"times = [0.0, {L_DEFAULT / 2:g}, {L_DEFAULT:g}]   # rest, the waypoint at L/2, rest",
        f"values = [{zeros}, {_fmt(init.amplitude, 4)}, {zeros}]   # offsets from the rest "
        f"point: {REACH:.0%} of each range (0.3 where unlimited, at most 0.5), 10 % of the range "
        "kept clear beyond",
        "relative = true",
        "",
        "[grid]",
        f"L = {L_DEFAULT:g}                     # one learning trial [s] (the reference's span)",
        f"dt = {init.dt:g}                  # the multiple of the model's timestep nearest 2 ms",
        "",
        "[tail]                      # observe 2 s past each period, pull the state back to rest",
        "T = 2.0                     # [s]",
        "w = 1.0                     # the tail term's weight, as the tracking term's",
        "",
        *(
            model_law_lines(init, standin)
            if model and not _has_friction(init)
            else [*(FRICTION_MODEL_LINES if model else []), *LBFGS_LINES, *_probe_lines(init)]
        ),
        "",
        "[scheduler]",
        'kind = "repetitive"',
        f"b = {init.ball:.3g}                   # the ball of the wait: every trial starts "
        f"within it; {init.ball_from}",
        *_stalled_line(init),
        "periods = 150               # ≥ 1000× lower cost on every robot measured (docs/hardware.md)",
        "",
        "[safety]                    # the envelope: joint ranges less 5 % of their width",
        "y_margin = 0.05             # a trial leaving it is unsafe: the law steps back",
    ]
    return "\n".join(out) + "\n"


def _stalled_line(init: RobotInit) -> list[str]:
    """``b_stalled``: the dead band's ball, for the rest of a run once a wait stalls in it."""
    ball, why = wait_ball(init)
    if ball <= init.ball:
        return []
    return [f"b_stalled = {ball:.3g}           # once a wait ends at max_wait outside b: {why}"]


def _has_friction(init: RobotInit) -> bool:
    return bool(init.friction.size and np.any(init.friction > 0))


#: ``--model`` on an MJCF with dry friction: why the file keeps L-BFGS.
FRICTION_MODEL_LINES = [
    "# --model: this MJCF has dry friction (frictionloss), and its derivative across the "
    "stiction band is",
    "# not the plant's, so the model's curvature would mislead the law; measured gradients "
    "alone learn it",
    "# (benchmarks/bench_trials.py, the zoo arms with friction in the model).",
]


def _probe_lines(init: RobotInit) -> list[str]:
    """``probe_min`` = 3 f per joint where the model has dry friction (none without)."""
    if not init.friction.size or not np.any(init.friction > 0) or init.probe_friction <= 0:
        return []
    why = (
        "the probe crosses the stiction band"
        if init.probe_friction >= PROBE_FRICTION
        else f"lowered from {PROBE_FRICTION:g} × by the check: a larger probe left the envelope"
    )
    return [
        f"probe_min = {_fmt(init.probe_friction * init.friction)}   # "
        f"{init.probe_friction:g} × each joint's frictionloss: {why}"
    ]


LBFGS_LINES = [
    "[law]                       # the recommended law for a new robot: no gain to tune",
    'kind = "lbfgs"',
    'scaling = "channels"        # each joint\'s step scaled by its own curvature, measured by '
    "the probe",
]


def model_law_lines(init: RobotInit, standin: bool = False) -> list[str]:
    """``[law]`` when the MJCF is also a model of the plant: measured gradients with the
    model's curvature (:class:`philc.laws.ModelCurvatureLaw`), ``[law.model]`` the MJCF with
    the plant's keys (a stand-in's plant is a device: its keys are written out)."""
    out = [
        "[law]                       # the MJCF is also a model of the plant: the gradient "
        "measured, the curvature from the model (no gain to tune)",
        'kind = "model-curvature"',
        *_probe_lines(init),
        "",
        "[law.model]                 # the model: this MJCF"
        + ("" if standin else ", with [plant]'s other keys")
        + "; point file at another MJCF to learn with a model of your own",
        'model = "mujoco"',
        f'file = "{init.source}"',
    ]
    if standin:  # the plant is a device: the model's keys and gains in full
        out += [
            f"actuators = {_quoted(init.actuators)}",
            f"joints = {_quoted(init.joints)}",
            f"substeps = {init.substeps}",
            f"KP = {_fmt(init.KP)}",
            f"KD = {_fmt(init.KD)}",
            f"setpoint = {_fmt(init.setpoint)}",
            f"gravity_compensation = {'true' if init.gravity else 'false'}",
        ]
    return out


def _quoted(names: list) -> str:
    return "[" + ", ".join(f'"{n}"' if isinstance(n, str) else str(n) for n in names) + "]"


def write_init(
    model: str,
    output: str | Path | None = None,
    *,
    joints: list[str] | None = None,
    name: str | None = None,
    force: bool = False,
    standin: bool = False,
    model_law: bool = False,
) -> tuple[Path, str]:
    """Inspect ``model``, write its first run to ``output`` (``<model>.toml`` here by
    default; an existing file only with ``force``; ``standin``: as a real-time device run by
    :class:`philc.MujocoStandIn`; ``model_law``: the MJCF as the law's model too,
    :func:`model_law_lines`); return the path and a one-line summary."""
    init = inspect_model(model, joints)
    stem = Path(init.file).stem
    path = Path(output) if output is not None else Path(f"{stem}.toml")
    if path.exists() and not force:
        raise InvalidArgumentError(f"`{path}` exists; pass --force to overwrite it, or -o another")
    check = prove(init, name, path, model_law)
    text = init_config(init, name, standin, model_law)
    _spec(text, path)
    path.write_text(text)
    servo = sum(g.startswith("position servo") for g in init.gains_from)
    parts = [
        f"wrote {path}: {len(init.joints)} joints ({', '.join(map(str, init.joints))})",
        f"KP/KD from {servo} servos and {len(init.joints) - servo} by the rule",
        f"setpoint from {init.setpoint_from.split(' (')[0]}",
    ]
    if init.skipped:
        parts.append(f"skipped {len(init.skipped)}: {'; '.join(init.skipped)}")
    parts += init.changes
    parts.append(check.summary())
    return path, "; ".join(parts) + f". Run it: philc run {path}"


#: How many times the check may halve ``probe_min`` before it leaves it out.
PROBE_HALVINGS = 5


def _soften_probe(init: RobotInit, check, name, path, model_law):  # noqa: ANN001, ANN202
    """Where the first probe left the envelope and ``probe_min`` made it that large, halve
    ``probe_min`` (at most :data:`PROBE_HALVINGS` times, then leave it out) until the probe
    stays inside, and say so; the check of the file as it then is."""
    from .init_check import check_spec

    def probe_unsafe(c) -> bool:  # noqa: ANN001
        return any(p.startswith("period 2 left the safety envelope") for p in c.problems)

    if not (probe_unsafe(check) and np.any(init.friction > 0)):
        return check
    for k in range(PROBE_HALVINGS + 1):
        init.probe_friction = PROBE_FRICTION / 2 ** (k + 1) if k < PROBE_HALVINGS else 0.0
        check = check_spec(_spec(init_config(init, name, model=model_law), path))
        if not probe_unsafe(check):
            break
    init.changes.append(
        f"probe_min {PROBE_FRICTION:g} f -> {init.probe_friction:g} f (the first probe left "
        "the safety envelope)"
    )
    return check


def _spec(text: str, path: Path):  # noqa: ANN202 - a RunSpec of the text as if read from path
    import tomllib

    from ..config import RunSpec

    return RunSpec.from_dict(tomllib.loads(text), str(path), text, path.parent.resolve())


#: How many times the check may soften gains or shrink waypoints before it refuses.
ATTEMPTS = 12
#: The smallest waypoint the check shrinks to, as a share of the one chosen first.
SMALLEST_REACH = 0.1


def prove(init: RobotInit, name: str | None, path: Path, model_law: bool = False):  # noqa: ANN201 - an InitCheck
    """Check the file ``init`` describes on the model (:mod:`philc.experiments.init_check`)
    and fix what fails, changing ``init`` and saying so in ``init.changes``: a joint whose
    reference takes more force than :data:`~philc.experiments.init_check.FORCE_SHARE` of its
    actuator's range gets a smaller waypoint, in proportion to the excess (the inverse dynamics
    of a reference scaled by s scale nearly by s: velocities and accelerations by s, the
    centripetal terms by s²), at most down to :data:`SMALLEST_REACH` of the first choice. What
    is still wrong (a reference no waypoint makes feasible, a wait that does not settle, a
    trial outside the envelope) is refused in one line naming the joint and the number.
    """
    from .init_check import FORCE_SHARE, check_spec

    first = init.amplitude.copy()
    needed: dict[int, tuple[float, float]] = {}  # the joints shrunk: their first need, range
    for _ in range(ATTEMPTS):
        check = check_spec(_spec(init_config(init, name, model=model_law), path))
        over = np.flatnonzero(check.over > 1.0)
        if not over.size:
            break
        for i in over.tolist():
            joint, need, force = init.joints[i], check.peak_force[i], check.force_range[i]
            scale = 0.9 * FORCE_SHARE * force / need
            if abs(init.amplitude[i]) * scale < SMALLEST_REACH * abs(first[i]):
                raise InvalidArgumentError(
                    f"philc init: joint {joint!r} cannot follow even a waypoint "
                    f"{SMALLEST_REACH:.0%} of {abs(first[i]):.3g}: following it takes "
                    f"{need:.4g} of force, the actuator gives ±{force:.4g}; raise its force "
                    f"range or drive fewer joints (--joints)"
                )
            needed.setdefault(i, (need, force))
            init.amplitude[i] *= scale
    for i, (need, force) in needed.items():
        init.changes.append(
            f"{init.joints[i]}: waypoint {first[i]:.3g} -> {init.amplitude[i]:.3g} (following "
            f"the first took {need:.4g} of force, the actuator gives ±{force:.4g})"
        )
    check = _soften_probe(init, check, name, path, model_law)
    if check.problems and "the wait after period" in check.problems[0]:
        ball, why = wait_ball(init)
        if ball > init.ball:  # the waits stalled in dry friction's dead band: a ball around it
            init.ball, init.ball_from = ball, why
            init.changes.append(f"b {BALL:g} -> {ball:.3g} ({why})")
            check = check_spec(_spec(init_config(init, name, model=model_law), path))
    if check.problems:
        raise InvalidArgumentError(f"philc init: {check.problems[0]}")
    return check
