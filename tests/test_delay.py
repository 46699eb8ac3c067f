"""Input delay: exact shifts by whole steps, linear interpolation between, the command kept in
the trial, the configuration key, and the sweep's sizes that scale it."""

import numpy as np
import pytest

import philc
from philc.config import ConfigError
from philc.engine.runner import build
from philc.errors import InvalidArgumentError
from philc.experiments.reproduce import paper_config_path, paper_spec
from philc.plants import DelayedPlant, SimulatedPlant
from philc.plants.delay import delay_signal


def test_delay_signal_shifts_and_interpolates() -> None:
    t = np.linspace(0.0, 1.0, 101)
    u = np.stack([t, np.sin(3 * t)], -1)
    # 5 whole steps: the samples themselves, moved
    d = delay_signal(t, u, 0.05)
    np.testing.assert_array_equal(d[5:], u[:-5])
    assert not d[:5].any()
    # between nodes: linear interpolation is exact for the ramp
    d = delay_signal(t, u, 0.0137)
    late = t >= 0.0137
    np.testing.assert_allclose(d[late, 0], t[late] - 0.0137, atol=1e-15)
    assert not d[~late].any()


def test_delayed_plant_equals_the_plant_driven_by_the_shifted_input() -> None:
    grid = philc.TimeGrid(2.0, 1e-2)
    system = philc.TwoLinkArm().closed_loop()
    u = np.stack([np.sin(grid.t), np.cos(2 * grid.t)], -1)
    plant = DelayedPlant(SimulatedPlant(system, grid), 0.03)
    trial = plant.run(u)
    shifted = np.zeros_like(u)
    shifted[3:] = u[:-3]
    ref = philc.simulate(system, grid, shifted, np.zeros(4))
    np.testing.assert_array_equal(trial.y, ref.y)
    np.testing.assert_array_equal(trial.u, u)  # the command, not what arrived
    assert np.max(np.abs(trial.y - philc.simulate(system, grid, u, np.zeros(4)).y)) > 1e-4
    with pytest.raises(InvalidArgumentError, match="delay"):
        DelayedPlant(SimulatedPlant(system, grid), 2.0)


def test_configuration_key_builds_the_delayed_plant_and_refuses_bad_values() -> None:
    spec = paper_spec("tracking").with_({"plant.input_delay": 0.005})
    plant = build(spec).plant()
    assert isinstance(plant, DelayedPlant) and plant.delay == 0.005
    assert not isinstance(build(paper_spec("tracking")).plant(), DelayedPlant)
    # the default leaves the fingerprint of older run directories unchanged
    assert "plant.input_delay" in paper_spec("tracking").flat()
    assert spec.fingerprint() != paper_spec("tracking").fingerprint()
    for bad, msg in ((-0.001, "non-negative"), (4.0, "shorter than the period")):
        with pytest.raises(ConfigError, match=msg):
            paper_spec("tracking").with_({"plant.input_delay": bad})


def test_sweep_scaled_keys_grow_with_the_mismatch_size(tmp_path) -> None:
    from philc.engine.sweep import SweepSpec

    text = """
[sweep]
base = "{base}"
[sweep.axes]
mismatch = [0.0, 0.25, 0.5]
[sweep.random]
n = 2
[sweep.random.factors]
"plant.b1" = 1.0
[sweep.scaled]
"plant.input_delay" = 0.02
"""
    base = paper_config_path("tracking")
    path = tmp_path / "s.toml"
    path.write_text(text.format(base=base))
    sweep = SweepSpec.from_toml(path)
    delays = [p.spec.plant["input_delay"] for p in sweep.points]
    assert delays == [0.0, 0.0, 0.005, 0.005, 0.01, 0.01]
    path.write_text(
        text.format(base=base).replace("mismatch = [0.0, 0.25, 0.5]", '"law.gain" = [1.0]')
    )
    with pytest.raises(ConfigError, match="mismatch"):
        SweepSpec.from_toml(path)
    path.write_text(text.format(base=base).replace("plant.input_delay", "plant.nope"))
    with pytest.raises(ConfigError, match="nope"):
        SweepSpec.from_toml(path)
