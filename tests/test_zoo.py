"""Three fixed arms of the zoo (``philc.experiments.zoo``), arms nobody tuned for: what
`philc init` promises of its file holds on each. Either it refuses in one line, or the file it
writes runs all its periods with no edit: every wait reaches the ball, and the learned input
is no worse than the first. (What zoo arms learn is ``benchmarks/bench_zoo.py``'s to measure.)"""

import pytest

pytest.importorskip("mujoco")

from philc.engine.runner import run_spec  # noqa: E402
from philc.errors import PhilcError  # noqa: E402
from philc.experiments.init_file import write_init  # noqa: E402
from philc.experiments.zoo import zoo, zoo_arm  # noqa: E402


def test_the_zoo_is_its_seed():
    assert zoo_arm(5).xml == zoo_arm(5).xml and zoo_arm(5).xml != zoo_arm(6).xml
    assert [a.seed for a in zoo(3, 1)] == [a.seed for a in zoo(3, 1)]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_init_files_of_zoo_arms_run_with_no_edit(tmp_path, seed):
    arm = zoo_arm(seed)
    xml = tmp_path / f"{arm.name}.xml"
    xml.write_text(arm.xml)
    try:
        path, _ = write_init(str(xml), tmp_path / f"{arm.name}.toml")
    except PhilcError as exc:  # refused before any trial: one line, naming why
        assert "\n" not in str(exc) and str(exc).startswith("philc init: "), exc
        return
    history = run_spec(path, progress=False)
    assert history.stopped is None and len(history) == 150, history.stopped
    assert all(r.reached for r in history.records), arm.description
    assert history.learned.cost <= history.nominal_costs[0], arm.description
