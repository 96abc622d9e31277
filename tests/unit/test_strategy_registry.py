"""The gaze strategy registry (gaze_common.strategy_registry): entry points of group
gaze_allocation.strategies, the built-ins gaze_controller registers, a plugin from a
distribution that is only on sys.path, and what every registered class declares."""
import os
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from gaze_common import strategy_registry as registry
from gaze_common.convert import conditions_reason
from gaze_common.diffusion import DiffusionLaw
from gaze_common.params import Param
from gaze_common.testing import SyntheticIsotropicModel
from gaze_common.vocabulary import DEFAULT_CONDITIONS, KIND_OBJECT, ORACLE, PAPER_STRATEGIES
from gaze_controller.strategies import (
    ArmStatus,
    EntityBelief,
    GazeContext,
    GazeStrategy,
    RewardBasedStrategy,
    TimedRewardStrategy,
    TrialInfo,
)
from gaze_experiments.conditions import make_conditions

BUILTINS = ("reward", "random", "round_robin", "reward_timed", "unc", "ru")
ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "gaze_strategy_example"

PLUGIN = '''
from gaze_common.params import Param
from gaze_controller.strategies import GazeDecision, GazeStrategy


class LowestIdStrategy(GazeStrategy):
    name = "{name}"
    label = "lowest id"
    style = ("tab:gray", "*")
    params = (Param("offset_m", 0.0, "added to the fixation's x (m)", -0.1, 0.1),)

    def __init__(self, *args, offset_m=0.0, **kw):
        super().__init__(*args, **kw)
        self.offset_m = offset_m

    @classmethod
    def from_params(cls, values, trial, **common):
        return cls(offset_m=values["offset_m"], **common)

    def _choose(self, context):
        b = min(context.beliefs, key=lambda b: int(b.entity_id))
        fix = self.fixation_of(b, self._table_z(context))
        fix[0] += self.offset_m
        return GazeDecision(self.name, fix, entity_id=int(b.entity_id))
'''


def make_distribution(root, dist="tmp-gaze-plugin", module="tmp_gaze_plugin", name="lowest_id",
                      value=None):
    """A distribution importlib.metadata finds on ``root``: a module and NAME-0.1.dist-info."""
    root.mkdir(parents=True, exist_ok=True)
    (root / f"{module}.py").write_text(PLUGIN.format(name=name))
    info = root / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        f"[{registry.GROUP}]\n{name} = {value or module + ':LowestIdStrategy'}\n")
    return root


@pytest.fixture
def plugin_path(tmp_path, monkeypatch):
    """Put a temporary distribution on sys.path (undone after the test, its module unloaded)."""
    def add(*args, **kw):
        root = make_distribution(tmp_path / f"site{len(added)}", *args, **kw)
        monkeypatch.syspath_prepend(str(root))
        added.append(kw.get("module", "tmp_gaze_plugin"))
        return root
    added = []
    yield add
    for module in added:
        sys.modules.pop(module, None)


def test_the_builtins_are_registered_by_gaze_controller_in_the_papers_order_first():
    assert registry.names(registry.HOME) == BUILTINS[:3] + tuple(sorted(BUILTINS[3:]))
    assert registry.names()[:3] == PAPER_STRATEGIES and set(BUILTINS) <= set(registry.names())
    assert registry.values()[-1] == ORACLE and ORACLE not in registry.names()
    for name in BUILTINS:
        assert registry.load(name).name == name
    assert registry.load("reward") is RewardBasedStrategy


def test_names_import_no_strategy():
    code = ("import sys; from gaze_common import strategy_registry as r; n = r.names(); "
            "assert 'reward' in n, n; assert not [m for m in sys.modules if m.startswith('gaze_controller')]")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=60)


def test_an_unknown_name_is_refused_everywhere_with_the_registered_names():
    listed = ", ".join(registry.values())
    with pytest.raises(registry.UnknownStrategy, match=re.escape(listed)):
        registry.check("nearest")
    assert registry.check("unc") == "unc" and registry.check(ORACLE) == ORACLE
    with pytest.raises(registry.UnknownStrategy, match="registered: reward, random, round_robin"):
        registry.load(ORACLE)        # no class of its own: the arbiter looks round-robin for it
    with pytest.raises(ValueError, match=re.escape(listed)):
        make_conditions(strategy="nearest")
    msg = SimpleNamespace(**{**DEFAULT_CONDITIONS, "trial_id": 1, "strategy": "nearest"})
    assert listed in conditions_reason(msg)
    assert conditions_reason(SimpleNamespace(**{**vars(msg), "strategy": "ru"})) is None
    assert "must be a registered gaze strategy" in Param("strategy", "reward", "",
                                                         check=registry.param_check).validate("x")


def test_a_strategy_of_a_distribution_on_the_path_is_found_and_loaded(plugin_path):
    assert "lowest_id" not in registry.names()
    plugin_path()
    assert registry.names()[-1] == "lowest_id" and registry.names(registry.HOME) == registry.names()[:6]
    assert registry.check("lowest_id") == "lowest_id"
    assert make_conditions(strategy="lowest_id").strategy == "lowest_id"
    cls = registry.load("lowest_id")
    assert issubclass(cls, GazeStrategy) and cls.label == "lowest id"
    s = cls.from_params({"offset_m": 0.01}, TrialInfo(), search=None, seed=0)
    beliefs = [EntityBelief(i, KIND_OBJECT, np.full((10, 2), 0.1 * i)) for i in (3, 2, 5)]
    d = s.decide(GazeContext(beliefs=beliefs, arms=[], camera_xyz=np.zeros(3), table_z=0.0))
    assert d.entity_id == 2 and d.strategy == "lowest_id" and d.fixation_xyz[0] == pytest.approx(0.21)


def test_the_path_is_read_again_when_it_changes(plugin_path):
    before = registry.names()
    plugin_path()
    assert len(registry.names()) == len(before) + 1


def test_a_bad_registration_is_refused_with_its_distribution(plugin_path):
    plugin_path(name="reward", dist="shadow", module="shadow_mod")
    with pytest.raises(ValueError, match="'reward' is registered twice: by ") as err:
        registry.names()
    assert "gaze_controller (gaze_controller.strategies.reward:RewardBasedStrategy)" in str(err.value)
    assert "shadow (shadow_mod:LowestIdStrategy)" in str(err.value)


@pytest.mark.parametrize("name", [ORACLE, "Bad-Name"])
def test_a_reserved_or_bad_name_is_refused(plugin_path, name):
    plugin_path(name=name, dist="badname", module="badname_mod")
    with pytest.raises(ValueError, match="badname registers a gaze strategy named"):
        registry.names()


def test_a_class_under_another_name_is_refused_when_loaded(plugin_path):
    plugin_path(name="alias", value="tmp_gaze_plugin:LowestIdStrategy")
    (Path(sys.path[0]) / "tmp_gaze_plugin.py").write_text(PLUGIN.format(name="lowest_id"))
    with pytest.raises(ValueError, match="but its name is 'lowest_id'"):
        registry.load("alias")


@pytest.mark.parametrize("name", registry.names())
def test_every_registered_strategy_declares_label_style_and_params(name):
    cls = registry.load(name)
    assert issubclass(cls, GazeStrategy) and cls.name == name
    assert isinstance(cls.label, str) and cls.label
    colour, marker = cls.style
    assert isinstance(colour, str) and isinstance(marker, str)
    assert isinstance(cls.params, tuple) and all(isinstance(p, Param) for p in cls.params)
    own = [p.name for p in cls.params]
    assert len(set(own)) == len(own) and all(re.fullmatch(r"[a-z][a-z0-9_]*", n) for n in own)
    assert all(p.validate(p.default) is None and p.description for p in cls.params)
    s = cls.from_params({p.name: p.default for p in cls.params}, TrialInfo(), search=None, seed=0)
    assert isinstance(s, cls)


def test_the_built_in_labels_are_fig3s():
    labels = {n: registry.load(n).label for n in BUILTINS}
    assert labels == {"reward": "reward-based", "random": "random", "round_robin": "round-robin",
                      "reward_timed": "timing-aware reward (RUG-t)", "unc": "Unc", "ru": "RU"}


def test_reward_timed_builds_from_its_own_parameters_the_decision_delay_and_the_trials_diffusion_law():
    values = {"gaze_time_s": 0.5}
    law = DiffusionLaw(2.0, 1.0, 0.02, "single")
    s = TimedRewardStrategy.from_params(values, TrialInfo(decision_delay_s=0.65, diffusion=law), seed=1)
    assert s.gaze_time_s == pytest.approx(1.15)
    assert s.diffusion == law          # the trial's law, the memory's: no parameter of its own
    assert {p.name for p in TimedRewardStrategy.params} == set(values)
    assert TimedRewardStrategy.from_params(values, TrialInfo(), seed=1).diffusion == DiffusionLaw()


def _scene(seed):
    rng = np.random.default_rng(seed)
    beliefs = [EntityBelief(i, KIND_OBJECT, np.array([0.25, -0.15 + 0.05 * i]) + 0.01 * rng.standard_normal((50, 2)))
               for i in range(1, 6)]
    arms = [ArmStatus(name="right", state=5, q_row=np.array([-4.0, -5.0, -6.0, np.nan, np.nan]),
                      option_targets=[1, 0, 0, 0, 0], threshold=0.01)]
    return GazeContext(beliefs=beliefs, arms=arms, camera_xyz=np.array([0.0, -0.03, 0.35]),
                       model=SyntheticIsotropicModel(), table_z=0.0, n_imagined=10)


def test_the_example_plugin_is_reward_at_epsilon_0_and_explores_at_1(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE))
    from gaze_strategy_example.epsilon_reward import EpsilonRewardStrategy
    assert [p.name for p in EpsilonRewardStrategy.params] == ["epsilon"]
    greedy = EpsilonRewardStrategy.from_params({"epsilon": 0.0}, TrialInfo(), seed=4)
    reward = RewardBasedStrategy(seed=4)
    for k in range(5):
        assert greedy.decide(_scene(k)).entity_id == reward.decide(_scene(k)).entity_id
    explore = EpsilonRewardStrategy.from_params({"epsilon": 1.0}, TrialInfo(), seed=4)
    seen = {explore.decide(_scene(0)).entity_id for _ in range(60)}
    assert seen == {1, 2, 3, 4, 5}
    with pytest.raises(ValueError):
        EpsilonRewardStrategy(epsilon=1.5)


def test_the_command_lines_refuse_an_unknown_strategy_with_the_registered_ones(tmp_path, capsys):
    from gaze_experiments import fig3, run_trial
    from gaze_experiments.sweep import cli
    assert cli.main(["--out", str(tmp_path / "rows.csv"), "--strategies", "reward,nearest"]) == 2
    assert "unknown strategies ['nearest']; registered: " + ", ".join(registry.values()) in capsys.readouterr().err
    with pytest.raises(SystemExit):
        run_trial.parse_args(["--strategy", "nearest"])
    assert "invalid choice: 'nearest'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="unknown strategy 'nearest' in --strategies; known: reward, random"):
        fig3.parse_strategies("reward,nearest")
    assert run_trial.main(["--check", "--strategy", "reward_timed"]) == 0
