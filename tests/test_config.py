"""The run description: registries, generated reference, layering, user kinds, bad input."""

import ast
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import philc
from philc.config import LAWS, ConfigError, RunSpec, build
from philc.config.docs import config_reference
from philc.engine.runner import run_spec
from philc.experiments.reproduce import paper_config_path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "philc"

#: Layers from the bottom: a module may import its own layer and those below, never above.
LAYERS = [
    {
        "errors",
        "_validate",
        "_netcdf",
        "_jaxpr_c",
        "_ckernel",
        "_ckernel_jacobians",
        "_ctext",
        "_structural",
        "_program_cache",
        "_interrupt",
        "_lazy",
        "signals",
        "__version__",
        "compile_cache",
        "params",
    },
    {"systems"},
    {"simulation", "linearize", "quadratic_step"},
    {"symmetry", "costs", "references", "reference_files", "noise_level"},
    {"plants", "tail", "safety"},
    {"laws"},
    {"schedulers", "plotting"},  # a History draws itself; plotting knows no files
    {"config"},
    {"store", "optimum", "optimum_casadi"},
    {"report"},
    {"engine"},  # runs a configuration: below the studies that use it
    {"experiments"},
    {"watch"},  # a top-floor tool: reads the store, imported only by the CLI
    {"cli", "__main__"},
]


def _layer(module: str) -> int:
    parts = module.split(".")
    for n in range(len(parts), 0, -1):  # the most specific entry first
        prefix = ".".join(parts[:n])
        for i, names in enumerate(LAYERS):
            if prefix in names:
                return i
    raise AssertionError(f"module {module!r} is in no layer; add it to LAYERS")


def _imports(path: Path, package: list[str]) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base[1:] + ([node.module] if node.module else []))
                if not mod:  # "from . import x" at the top of philc
                    out += [a.name for a in node.names]
                elif node.module is None:
                    out += [f"{mod}.{a.name}" for a in node.names]
                else:
                    out.append(mod)
            elif node.module and node.module.startswith("philc."):
                out.append(node.module[len("philc.") :])
        elif isinstance(node, ast.Import):
            out += [a.name[len("philc.") :] for a in node.names if a.name.startswith("philc.")]
    return out


def test_no_module_imports_an_upper_layer():
    bad = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[1] == "examples":
            continue  # the shipped examples are scripts a user runs, not modules of philc
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if parts == ["philc"]:
            continue  # the package's public face re-exports every layer
        package = parts if path.name == "__init__.py" else parts[:-1]
        own = _layer(".".join(parts[1:]))
        for mod in _imports(path, package):
            if mod and _layer(mod) > own:
                bad.append(f"{'.'.join(parts)} imports {mod}")
    assert not bad, "\n".join(bad)


LAZY_PACKAGES = (
    "philc.laws",
    "philc.systems",
    "philc.plotting",
    "philc.experiments",
    "philc.config",
)
_SCRIPT = """
import importlib, pkgutil, sys, types
QUICK = sys.argv[1]
# a sweep's client: validating a sweep and enabling the cache load no JAX, SciPy or matplotlib
from philc.compile_cache import enable_compilation_cache
enable_compilation_cache()
from philc.engine.sweep import SweepSpec
from philc.engine.sweep_run import run_sweep
sweep = SweepSpec.from_toml(QUICK)
specs = [p.spec.to_dict() for p in sweep.points]
heavy = sorted(m for m in ("jax", "scipy", "matplotlib") if m in sys.modules)
# every submodule first, then every exported name: none may be shadowed by a submodule
for pkg in sys.argv[2:]:
    mod = importlib.import_module(pkg)
    for info in pkgutil.walk_packages(mod.__path__, pkg + "."):
        importlib.import_module(info.name)
shadowed = [f"{pkg}.{n}" for pkg in sys.argv[2:] for n in importlib.import_module(pkg).__all__
            if isinstance(getattr(importlib.import_module(pkg), n), types.ModuleType)]
print(len(specs), heavy, shadowed)
"""


def test_a_sweep_is_validated_without_jax_and_lazy_names_are_never_modules():
    """The lazy packages load their names on first use, so `philc sweep`'s own process (which
    only validates, schedules and combines) starts without JAX's import; a submodule named
    like an export (``config.build``, ``systems.equilibrium``) would shadow it after import."""
    quick = Path(__file__).parents[1] / "examples" / "robustness_quick.toml"
    res = subprocess.run(
        [sys.executable, "-c", _SCRIPT, str(quick), *LAZY_PACKAGES],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.split(None, 1) == ["72", "[] []\n"]


def test_docs_config_md_is_generated_from_the_registries():
    shipped = (ROOT / "docs" / "config.md").read_text()
    assert shipped == config_reference(), "run `python -m philc.config.docs > docs/config.md`"
    for kind in LAWS.names():
        assert f'kind = "{kind}"' in shipped
        for key in LAWS[kind].params:
            assert f"`{key}`" in shipped


@pytest.mark.parametrize(
    "name", ["tracking", "optimal", "rest-to-rest", "tracking-mujoco", "optimal-mujoco"]
)
def test_shipped_configs_round_trip_through_their_resolved_form(name):
    spec = RunSpec.from_toml(paper_config_path(name))
    again = RunSpec.from_dict(spec.to_dict())
    assert again.fingerprint() == spec.fingerprint() and not spec.diff(again)
    assert (
        RunSpec.from_dict(__import__("tomllib").loads(spec.to_toml())).to_dict() == spec.to_dict()
    )


def test_every_law_kind_builds_from_toml_and_validates_its_keys(tmp_path):
    base = {"grid": {"dt": 0.01}, "cost": {"tracking": {}}}
    for kind in LAWS.names():
        spec = RunSpec.from_dict({**base, "law": {"kind": kind}})
        law = build(spec).law()
        assert isinstance(law, philc.Law) and spec.law.kind == kind
        with pytest.raises(ConfigError, match=r"\[law\] nonsense: unknown key"):
            RunSpec.from_dict({**base, "law": {"kind": kind, "nonsense": 1}})
    with pytest.raises(ConfigError, match=r"\[law\] kind: must be one of"):
        RunSpec.from_dict({**base, "law": {"kind": "newton"}})
    with pytest.raises(ConfigError, match=r"\[tail\].*cannot learn with the observation tail"):
        RunSpec.from_dict({**base, "law": {"kind": "ptype"}, "tail": {}})
    with pytest.raises(ConfigError, match=r"\[law\] model: law 'huo' is model-free"):
        RunSpec.from_dict({**base, "law": {"kind": "huo", "model": {}}})
    with pytest.raises(ConfigError, match=r"\[law\] gain: must have 2 entries"):
        RunSpec.from_dict({**base, "law": {"gain": [1.0, 2.0, 3.0]}})
    with pytest.raises(ConfigError, match=r"\[law\] bounds: must have lower <= upper"):
        RunSpec.from_dict({**base, "law": {"bounds": [1.0, -1.0]}})
    with pytest.raises(
        ConfigError,
        match=r"\[law.model\] model: a model-based law needs a model it can linearise \(one of "
        r"\['mass-spring-damper', 'mujoco', 'planar-arm', 'two-link-arm'\]\); 'device' is not one",
    ):
        RunSpec.from_dict({**base, "law": {"kind": "model-gradient", "model": {"model": "device"}}})
    # an MJCF is a model: the paper's arm in MuJoCo as model-gradient's model
    mj = RunSpec.from_dict(
        {**base, "plant": {"model": "mujoco"}, "law": {"kind": "model-gradient"}}
    )
    assert type(build(mj).law().law_model.model).__name__ == "MujocoModel"


def test_law_model_may_differ_from_the_plant():
    spec = RunSpec.from_dict(
        {
            "grid": {"dt": 0.01},
            "cost": {"tracking": {}},
            "law": {"kind": "model-gradient", "model": {"b1": 2.5, "KD": [10.0, 3.0]}},
        }
    )
    model = spec.law["model"]
    assert model["b1"] == 2.5 and model["b2"] == spec.plant["b2"] and model["KD"] == [10.0, 3.0]
    assert model["KP"] == spec.feedback["KP"]
    setup = build(spec)
    x = np.array([0.1, 0.2, 0.3, -0.1])
    u = np.zeros(2)
    assert not np.allclose(setup.model.dynamics_at(x, u), setup.system.dynamics_at(x, u))


def test_with_changes_keys_and_revalidates():
    spec = RunSpec.from_toml(paper_config_path("tracking"))
    other = spec.with_({"law.kind": "lbfgs", "law.gain": 60.0, "scheduler.b": 0.02})
    assert other.law.kind == "lbfgs" and other.law["gain"] == 60.0 and other.law["memory"] == 10
    assert {k for k, _, _ in spec.diff(other)} >= {
        "law.kind",
        "law.gain",
        "scheduler.b",
        "law.memory",
    }
    assert other.fingerprint() != spec.fingerprint()
    assert spec.with_({"scheduler.periods": 3}).fingerprint() == spec.fingerprint()
    with pytest.raises(ConfigError, match="must be positive"):
        spec.with_({"scheduler.b": -1.0})


def test_a_user_law_runs_through_philc_run_after_one_registration(tmp_path):
    (tmp_path / "momentum_law.py").write_text((ROOT / "examples" / "momentum_law.py").read_text())
    cfg = tmp_path / "mine.toml"
    cfg.write_text(
        'name = "mine"\nplugins = ["momentum_law.py"]\n[grid]\ndt = 0.01\n'
        '[cost.tracking]\nreference = "rest-to-rest"\n[law]\nkind = "momentum"\n'
        "gain = 120.0\nbeta = 0.5\n[scheduler]\nperiods = 8\n"
    )
    out = tmp_path / "run"
    res = subprocess.run(
        [sys.executable, "-m", "philc.cli", "run", str(cfg), "--out", str(out), "--no-figures"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    h = RunSpec  # noqa: F841 - the run directory holds the law's state and its keys
    stored = (out / "config.toml").read_text()
    assert 'kind = "momentum"' in stored and "beta = 0.5" in stored
    from philc.store import RunStore

    hist = RunStore(out).load_history(philc.TimeGrid(4.0, 0.01)).history
    c = hist.nominal_costs
    assert len(hist) == 8 and np.all(np.diff(c) < 0), c
    assert "v" in hist.final_state.data
    LAWS.unregister("momentum")


def test_bad_configuration_values_are_refused_before_anything_runs(tmp_path):
    base = {"grid": {"dt": 0.01}}
    cases = [
        (
            {
                "cost": {
                    "tracking": {"reference": {"t": [0.0, 2.0, 1.0, 4.0], "values": [[0, 0]] * 4}}
                }
            },
            "strictly increasing",
        ),
        (
            {"cost": {"tracking": {"reference": {"t": [0.0, 3.0], "values": [[0, 0]] * 2}}}},
            r"cover \[0, L\]",
        ),
        (
            {"cost": {"tracking": {"reference": {"t": [0.0, 4.0], "values": [[0, 0], [0]]}}}},
            "row 1",
        ),
        (
            {"cost": {"tracking": {}}, "plant": {"x0": [0.0, 0.0]}},
            r"\[plant\] x0: must have 4 entries",
        ),
        (
            {"cost": {"via_points": {"times": [0.0, 5.0], "values": [[0, 0], [1, 1]]}}},
            r"must lie in \[0, L\]",
        ),
        (
            {"cost": {"via_points": {"times": [0.0], "values": [[0, 0], [1, 1]]}}},
            "one row per time",
        ),
        (
            {"cost": {"tracking": {}}, "noise": {"std": -1.0}},
            r"\[noise\] std: must be non-negative",
        ),
        (
            {"cost": {"tracking": {}}, "plugins": ["no_such_module_here"]},
            "importing 'no_such_module_here' failed",
        ),
        ({"cost": {}}, "needs at least one"),
    ]
    for extra, match in cases:
        with pytest.raises(ConfigError, match=match):
            RunSpec.from_dict({**base, **extra})
    binary = tmp_path / "garbage.toml"
    binary.write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ConfigError, match="not a text file"):
        RunSpec.from_toml(binary)


def test_noise_from_toml_is_reproducible():
    spec = RunSpec.from_dict(
        {
            "grid": {"dt": 0.01},
            "cost": {"tracking": {}},
            "noise": {"std": 1e-3, "seed": 3},
            "scheduler": {"periods": 4},
        }
    )
    a, b = run_spec(spec, progress=False), run_spec(spec, progress=False)
    np.testing.assert_array_equal(a.records[-1].y, b.records[-1].y)
    quiet = run_spec(spec.with_(noise=None), progress=False)
    assert not np.array_equal(a.records[0].y, quiet.records[0].y)


def test_repeats_compare_updates_not_repeated_trials():
    spec = RunSpec.from_dict(
        {
            "grid": {"dt": 0.01},
            "cost": {"tracking": {"reference": "rest-to-rest"}},
            "law": {"repeats": 2},
            "noise": {"std": 1e-3},
            "scheduler": {"periods": 16},
        }
    )
    h = run_spec(spec, progress=False)
    assert len(h.nominal) == 8 and h.nominal_costs.size == 4  # two nominal trials per update
    want = [np.mean([r.cost for r in h.nominal if r.iteration == k]) for k in range(4)]
    np.testing.assert_allclose(h.nominal_costs, want, rtol=0, atol=0)
    assert h.monotone == bool(np.all(np.diff(want) <= 0))


def test_shape_errors_are_caught_before_the_first_trial():
    g = philc.TimeGrid(1.0, 0.01)
    runs = []

    def run(u):
        runs.append(u)
        return np.zeros((g.n_nodes, 2))

    plant = philc.CallbackPlant(g, 2, run, lambda b, w: (0.0, True))
    short = philc.Cost(philc.Tracking(np.zeros((50, 2))))
    with pytest.raises(
        philc.errors.InvalidArgumentError, match="before the first trial.*shape \\(50, 2\\)"
    ):
        philc.run_repetitive(plant, philc.VariationalSymmetryLaw(short, g, 1.0), short, 2, 0.05)
    cost = philc.Cost(philc.Tracking(g.zeros(2)))
    law = philc.VariationalSymmetryLaw(cost, g, 1.0)
    with pytest.raises(philc.errors.InvalidArgumentError, match="`u0`.*shape \\(101, 3\\)"):
        philc.run_repetitive(plant, law, cost, 2, 0.05, state=law.init(g.zeros(3)))
    assert runs == []  # no experiment was spent on either


def test_the_layout_page_shows_the_layers_as_they_are():
    """docs/layout.md's table: row n names exactly the modules of LAYERS[n], and every module
    and package of philc (but the shipped examples) stands in a row."""
    page = (ROOT / "docs" / "layout.md").read_text()
    rows = re.findall(r"^\| (\d+) \| ([^|]+) \|", page, flags=re.M)
    shown = [{n.rstrip("/") for n in re.findall(r"`([^`]+)`", cells)} for _, cells in rows]
    assert [int(i) for i, _ in rows] == list(range(len(LAYERS))), rows
    for i, names in enumerate(LAYERS):
        assert shown[i] == names - {"__version__"}, (i, shown[i] ^ (names - {"__version__"}))
    tree = {p.stem for p in SRC.glob("*.py") if p.stem != "__init__"}
    tree |= {p.name for p in SRC.iterdir() if (p / "__init__.py").exists() and p.name != "examples"}
    assert tree <= set().union(*shown), sorted(tree - set().union(*shown))


def test_every_built_in_law_declares_its_keys_on_its_class():
    """A law's [law] keys, defaults and one-line docs are declared once, on the law class
    (config_params, from_config), and philc.config registers every built-in law from them
    with register_law, as a user's: the registry holds exactly those keys, builds with the
    class's from_config, and says the law takes [tail] exactly when its constructor takes
    `support` and [law.model] exactly when it declares `model`."""
    import inspect

    from philc.laws.base import Law

    def subclasses(cls):
        for sub in cls.__subclasses__():
            yield sub
            yield from subclasses(sub)

    built_in = {c.config_kind: c for c in subclasses(Law) if c.config_kind is not None}
    assert len(built_in) == 8 and set(built_in) <= set(LAWS.names()), sorted(built_in)
    for name, cls in built_in.items():
        kind = LAWS[name]
        assert dict(kind.params) == dict(cls.config_params), name
        assert kind.build == cls.from_config, name
        assert kind.tail == ("support" in inspect.signature(cls.__init__).parameters), name
        assert kind.model_based == ("model" in cls.config_params), name
        assert kind.doc == inspect.getdoc(cls).splitlines()[0], name


def test_a_law_declaring_keys_without_from_config_gets_its_support_and_box():
    """Law.from_config, the builder of every law that declares config_params but not how it
    is built: each key as its keyword, bounds as a box, the tail's support where the
    constructor takes one, and a clear refusal under [tail] where it does not."""
    from philc.config import LawContext, Param, register_law
    from philc.laws import FixedInputLaw
    from philc.params import number

    class Scaled(FixedInputLaw):
        """A fixed input that takes a scale, the box and the support."""

        config_params = {"scale": Param(2.0, "a number", number(), "float")}

        def __init__(self, cost, grid, scale=1.0, *, bounds=None, support=None):  # noqa: ANN001
            super().__init__(cost, grid, bounds=bounds, support=support)
            self.scale = scale

    class Untailed(FixedInputLaw):
        """A fixed input without a support."""

        config_params = {"scale": Param(2.0, "a number", number(), "float")}

        def __init__(self, cost, grid, scale=1.0, *, bounds=None):  # noqa: ANN001
            super().__init__(cost, grid, bounds=bounds)

    setup = build(RunSpec.from_dict({"name": "s", "grid": {"dt": 0.01}, "cost": {"tracking": {}}}))
    ctx = LawContext(setup.run_cost, setup.run_grid, 50, None, setup.x0, 2)
    try:
        register_law("scaled", Scaled)
        register_law("untailed", Untailed)
        assert LAWS["scaled"].tail and not LAWS["untailed"].tail
        law = LAWS["scaled"].make({"scale": 3.0, "bounds": [[-1, -1], [1, 1]]}, ctx)
        assert law.scale == 3.0 and law.support == 50 and law.bounds is not None
        with pytest.raises(
            philc.errors.InvalidArgumentError, match="Untailed does not take `support`"
        ):
            LAWS["untailed"].make({"scale": 3.0, "bounds": None}, ctx)
    finally:
        LAWS.unregister("scaled")
        LAWS.unregister("untailed")


def test_the_runner_loads_matplotlib_only_to_draw():
    """`philc run --no-figures` and a sweep's workers import the runner: matplotlib (≈0.4 s of
    imports) loads only when figures are drawn."""
    res = subprocess.run(
        [sys.executable, "-c", "import sys, philc.engine.runner; print('matplotlib' in sys.modules)"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0 and res.stdout.strip() == "False", res.stderr
