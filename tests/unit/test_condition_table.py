"""Trial keys are the sweep's memory: a resumed sweep skips the trials whose keys its
results file holds. These are the keys the code computed before the conditions had one
table (gaze_common.condition_table); they must not change, byte for byte."""
import pytest

from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep.results import trial_key

PINNED = [
    ({}, "reward|seed=0|thr=0.01|k=1|fov=60x40|len=300|init=4|plane=table"),
    (dict(seed=1003, strategy="random", threshold=0.025),
     "random|seed=1003|thr=0.025|k=1|fov=60x40|len=300|init=4|plane=table"),
    (dict(seed=7, strategy="round_robin", noise_factor=2.5, fov="25x20"),
     "round_robin|seed=7|thr=0.01|k=2.5|fov=25x20|len=300|init=4|plane=table"),
    (dict(seed=1000, strategy="reward", depth_plane="mid_height", trial_length=30, initial_objects=6),
     "reward|seed=1000|thr=0.01|k=1|fov=60x40|len=30|init=6|plane=mid_height"),
    (dict(seed=1014, strategy="round_robin", threshold=0.03, decision_time_mode="fixed", decision_time_s=0.65),
     "round_robin|seed=1014|thr=0.03|k=1|fov=60x40|len=300|init=4|plane=table|dt=fixed:0.65"),
    (dict(seed=42, strategy="oracle", decision_time_mode="measured", search="map"),
     "oracle|seed=42|thr=0.01|k=1|fov=60x40|len=300|init=4|plane=table|dt=measured:0.65|search=map"),
    (dict(seed=2 ** 31 - 1, strategy="unc", threshold=0.001, noise_factor=1.25, fov="35x25", trial_length=36000,
          initial_objects=0, search="map", depth_plane="table", decision_time_mode="fixed", decision_time_s=0.0),
     "unc|seed=2147483647|thr=0.001|k=1.25|fov=35x25|len=36000|init=0|plane=table|dt=fixed:0|search=map"),
    # decision_time_s is in the key only when the mode is not free
    (dict(seed=5, decision_time_s=1.5), "reward|seed=5|thr=0.01|k=1|fov=60x40|len=300|init=4|plane=table"),
    (dict(seed=3, threshold=0.0123456789, noise_factor=1.0000001, fov_horizontal=1.0, fov_vertical=0.5),
     "reward|seed=3|thr=0.0123457|k=1|fov=57.296x28.648|len=300|init=4|plane=table"),
]


#: the keys of the conditions added since (duration_cv and the diffusion law, issue 34):
#: shown only away from their default, after the older parts, in table order
PINNED_SINCE = [
    (dict(seed=1, duration_cv=0.2), "reward|seed=1|thr=0.01|k=1|fov=60x40|len=300|init=4|plane=table|dcv=0.2"),
    (dict(seed=1, diffusion_law="single"),
     "reward|seed=1|thr=0.01|k=1|fov=60x40|len=300|init=4|plane=table|dlaw=single"),
    (dict(seed=2, strategy="reward_timed", search="map", duration_cv=0.05, diffusion_after_s=3.0,
          diffusion_interval_s=0.5, diffusion_sigma_m=0.005, diffusion_law="periodic"),
     "reward_timed|seed=2|thr=0.01|k=1|fov=60x40|len=300|init=4|plane=table|search=map|dcv=0.05|dafter=3"
     "|dint=0.5|dsigma=0.005"),
    # at their defaults they leave the key as it was
    (dict(duration_cv=0.0, diffusion_after_s=1.5, diffusion_interval_s=1.5, diffusion_sigma_m=0.01,
          diffusion_law="periodic"), PINNED[0][1]),
]


@pytest.mark.parametrize("mapping,key", PINNED + PINNED_SINCE, ids=[k for _, k in PINNED + PINNED_SINCE])
def test_trial_keys_are_the_ones_sweeps_resume_by(mapping, key):
    assert trial_key(make_conditions(mapping)) == key


# -- the table is the one place: what derives from it ---------------------------------------
import argparse  # noqa: E402
import math  # noqa: E402
import re  # noqa: E402
from pathlib import Path  # noqa: E402
from types import SimpleNamespace  # noqa: E402

from gaze_common import condition_table as table  # noqa: E402
from gaze_common import strategy_registry  # noqa: E402
from gaze_common.condition_table import Condition  # noqa: E402
from gaze_common.convert import conditions_of_msg, conditions_reason  # noqa: E402
from gaze_common.vocabulary import DEFAULT_CONDITIONS  # noqa: E402
from gaze_experiments import conditions as C  # noqa: E402
from gaze_experiments import fig3, run_trial, search_report, strategy_report  # noqa: E402
from gaze_experiments.sweep import cli as sweep_cli  # noqa: E402
from gaze_experiments.sweep import results  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
#: the conditions added since the fifth results layout, and what rows from before them ran with
NEWER_BEFORE = {"perception": "estimated", "duration_cv": 0.0, "diffusion_after_s": 1.5, "diffusion_interval_s": 1.5,
                "diffusion_sigma_m": 0.01, "diffusion_law": "periodic"}
NEWER = tuple(NEWER_BEFORE)


def test_the_layouts_and_keys_on_disk_are_the_ones_derived():
    """Results files and reports on disk were written in these orders; the table yields them."""
    assert results.CONDITION_COLUMNS == ["strategy", "seed", "threshold", "noise_factor", "fov_h_deg", "fov_v_deg",
                                         "trial_length", "initial_objects", "fov_horizontal", "fov_vertical"]
    assert results.ADDED_CONDITION_COLUMNS == ["decision_time_mode", "decision_time_s", "search", "depth_plane"]
    assert results.CELL_COLUMNS == ("threshold", "noise_factor", "fov_h_deg", "fov_v_deg", "trial_length",
                                    "initial_objects", "depth_plane", "search", "decision_time_mode",
                                    "decision_time_s") + NEWER
    # the layout of the fifth, then the conditions added since (a layout of their own, at the end)
    assert results.COLUMNS_V5[-2:] == ["reset_s", "gap_s"] and len(results.LAYOUTS) == 7
    assert results.LAYOUTS[1] == results.COLUMNS_V5 + list(NEWER) and results.LAYOUTS[2] == results.COLUMNS_V5
    # then the graph's latencies (issue 33), a layout of their own
    assert results.COLUMNS == results.COLUMNS_V5 + list(NEWER) + results.LATENCY_COLUMNS == results.LAYOUTS[0]
    assert results.BEFORE_THE_COLUMN == {"decision_time_mode": "free", "search": "raster",
                                         "depth_plane": "mid_height", **NEWER_BEFORE}
    # but the oracle's rows, which perceived the ground truth
    assert table.before_value("perception", {"strategy": "oracle"}) == "ground_truth"
    assert table.before_value("perception", {"strategy": "reward"}) == "estimated"
    assert {"seed", "initial_objects"} <= results.INT_COLUMNS
    assert {"threshold", "noise_factor", "fov_h_deg", "fov_v_deg", "fov_horizontal", "fov_vertical",
            "trial_length", "decision_time_s", "duration_cv", "diffusion_after_s", "diffusion_interval_s",
            "diffusion_sigma_m"} <= results.FLOAT_COLUMNS
    assert fig3.EXTRA_DEFAULTS == {"depth_plane": "table", "decision_time_mode": "free", "decision_time_s": None,
                                   "search": "raster", **NEWER_BEFORE}
    assert fig3.SUMMARY_COLUMNS[-10:] == ["depth_plane", "decision_time_mode", "decision_time_s", "search",
                                         *NEWER]
    # the paper's conditions (Sec. 3) are the defaults
    assert C.Conditions().as_dict() == DEFAULT_CONDITIONS == table.defaults()
    assert C.Conditions().fov_deg == (60.0, 40.0) and DEFAULT_CONDITIONS["threshold"] == 0.01


def test_the_message_has_a_field_for_every_entry_and_no_other_condition():
    """Adding a condition means one entry and one message field: they must name each other."""
    types = {"uint32": int, "float64": float, "string": str}
    fields = {}
    for line in (ROOT / "msg_defs" / "msg" / "TrialConditions.msg").read_text().splitlines():
        m = re.match(r"\s*(\S+)\s+(\w+)", line.split("#", 1)[0])
        if m:
            fields[m.group(2)] = m.group(1)
    assert set(fields) - {e.message for e in table.TABLE} == {"trial_id", "issued", "world"}   # the world sets them
    for e in table.TABLE:
        assert types[fields[e.message]] is e.type, e.name


def test_every_condition_is_in_the_trial_key():
    """Two trials that differ in any condition must have two keys (or a sweep would take one
    for the other): every entry is named by a key part, its own or its group's or that of
    the condition it applies under (decision_time_s: in mode fixed's part)."""
    parts = " ".join(e.key for e in table.TABLE if e.key)
    for e in table.TABLE:
        assert "{" + e.name in parts or (e.shown and "{" + e.shown in parts), e.name
    later = [e for e in table.TABLE if e.key and not e.key_always]
    assert all(e.since != 1 for e in later)     # at its default a later one leaves older keys as they were


# -- a made-up condition reaches every key -------------------------------------------------

COLOUR = Condition("colour", str, "grey", "the table's colour: grey or red", choices=("grey", "red"),
                   flag="--colour", sweep="list", before="grey", cell=16, key="colour={colour}")


@pytest.fixture
def with_colour(monkeypatch):
    monkeypatch.setattr(table, "TABLE", table.TABLE + (COLOUR,))
    return COLOUR


def _row(**changes):
    row = dict(strategy="reward", seed=1000, base_seed=1000, trial_index=0, key="k", threshold=0.01,
               noise_factor=1.0, fov_h_deg=60.0, fov_v_deg=40.0, trial_length=300.0, initial_objects=4,
               depth_plane="table", search="raster", decision_time_mode="free", decision_time_s=0.65,
               **NEWER_BEFORE, colour="grey", placed_correct=3, decisions=10, decisions_searching=1)
    row.update(changes)
    return row


def test_a_condition_added_to_the_table_appears_in_every_key(with_colour):
    grey, red = _row(), _row(colour="red")
    # results.cell_key: its place is the last; a row from before the column reads as its before value
    assert results.cell_columns()[-1] == "colour"
    assert results.cell_key(grey)[-1] == "grey" and results.cell_key(red)[-1] == "red"
    assert results.cell_key({k: v for k, v in grey.items() if k != "colour"}) == results.cell_key(grey)
    # the search report's and the strategy report's cells
    assert search_report.cell_of(grey) != search_report.cell_of(red)
    assert strategy_report.report([grey, red]).count("### ") == 2
    assert "colour red" in strategy_report.report([red])
    # fig3's cells: a results row's Cond, and a panel's
    d = dict(fig3.EXTRA_DEFAULTS)          # a record's defaults from before the condition
    assert fig3.row_cond(grey, d) != fig3.row_cond(red, d)
    assert fig3.row_cond(red, d).colour == "red" and fig3.row_cond(_row(colour=""), d).colour == "grey"
    panel = fig3.make_panels("A")[0]
    assert panel.cond(1.0, {}, d) == fig3.row_cond(grey, d)
    assert panel.cond(1.0, {"colour": "red"}, d) == fig3.row_cond(red, d)
    assert fig3.check_extras({"colour": "red"}, "w") and "colour" in fig3.extra_defaults()
    with pytest.raises(ValueError, match="colour must be one of grey, red"):
        fig3.check_extras({"colour": "blue"}, "w")
    # the trial key: shown only away from the default, so every older key stays valid
    c = C.Conditions().as_dict()
    assert results.trial_key(SimpleNamespace(**c, colour="grey")) == PINNED[0][1]
    assert results.trial_key(SimpleNamespace(**c, colour="red")) == PINNED[0][1] + "|colour=red"
    # the results file: its column is a layout of its own, after the newest
    assert table.layout_columns(None) == [*NEWER, "colour"]


def test_a_condition_added_to_the_table_is_a_field_a_flag_and_a_message_check(with_colour):
    cls = C.conditions_class()
    assert cls().colour == "grey" and cls(colour="red").validate().colour == "red"
    with pytest.raises(ValueError, match="colour must be one of grey, red, got 'blue'"):
        cls(colour="blue").validate()
    msg = SimpleNamespace(**DEFAULT_CONDITIONS, trial_id=1, colour="blue")
    assert conditions_reason(msg) == "colour must be one of grey, red, got 'blue'"
    assert conditions_reason(SimpleNamespace(**{**vars(msg), "colour": "red"})) is None
    assert run_trial.parse_args(["--colour", "red"]).colour == "red"
    assert sweep_cli.parse_args(["--out", "x", "--colour", "grey,red"]).colour == ["grey", "red"]


# -- validation of Conditions and of the message agree with the table -----------------------

def _msg(**changes):
    return SimpleNamespace(**{**DEFAULT_CONDITIONS, "trial_id": 1, **changes})


def _outside(e):
    """A value below and one above the range of number ``e``."""
    step = 1 if e.type is int else max(abs(e.low), abs(e.high)) * 1e-3
    return e.type(e.low - step), e.type(e.high + step)


@pytest.mark.parametrize("e", table.TABLE, ids=lambda e: e.name)
def test_conditions_and_the_message_take_what_the_table_allows_and_refuse_the_rest(e):
    assert C.Conditions().validate() and conditions_reason(_msg()) is None
    if e.numeric:
        for good in (e.low, e.high, e.default):
            assert C.make_conditions({e.name: good}), good
            assert conditions_reason(_msg(**{e.message: good})) is None
        for bad in _outside(e):
            with pytest.raises(ValueError, match=f"{e.name} must be in"):
                C.make_conditions({e.name: bad})
            why = conditions_reason(_msg(**{e.message: bad}))
            if e.message_range:
                assert why.startswith(f"{e.name} must be in [{e.low}, {e.high}]"), why
            else:
                assert why is None        # the seed: the message's uint32 is its range
        if e.type is float:
            assert conditions_reason(_msg(**{e.message: math.nan})) == (
                "conditions must be finite numbers" if e.message_range else None)
        return
    choices = e.choice_values()
    if callable(e.choices):
        assert choices == strategy_registry.values()
    assert e.default in choices
    for good in choices:
        assert getattr(C.make_conditions({e.name: good}), e.name) == good
        assert conditions_reason(_msg(**{e.message: good})) is None
    with pytest.raises(ValueError, match=f"{e.name} must be one of"):
        C.make_conditions({e.name: "no-such-value"})
    assert f"{e.name} must be one of" in conditions_reason(_msg(**{e.message: "no-such-value"}))
    with pytest.raises(ValueError):
        C.make_conditions({e.name: ""})
    # '' in the message: the value the table says, or refused
    if e.message_empty is None:
        assert f"{e.name} must be one of" in conditions_reason(_msg(**{e.message: ""}))
    else:
        assert e.message_empty in choices and conditions_reason(_msg(**{e.message: ""})) is None
        assert conditions_of_msg(_msg(**{e.message: ""}))[e.name] == e.message_empty


# -- the command lines offer a flag for every entry that has one -----------------------------

def _flag_value(e):
    if e.group:
        return table.group_default_text(e.group)
    return str(e.default)


@pytest.mark.parametrize("e", [e for e in table.TABLE if e.flag], ids=lambda e: e.flag)
def test_run_trial_and_the_sweep_have_a_flag_for_every_entry_with_one(e):
    args = run_trial.parse_args([e.flag, _flag_value(e)])
    assert C.make_conditions(C.flag_values(args)) == C.Conditions()
    assert list(C.flag_values(args)) == [e.group or e.name]
    if e.sweep:
        args = sweep_cli.parse_args(["--out", "x", e.sweep_flag or e.flag, _flag_value(e)])
        assert sweep_cli.conditions_from_args(args) == [C.Conditions()]
    else:
        with pytest.raises(SystemExit):
            sweep_cli.parse_args(["--out", "x", e.flag, _flag_value(e)])


def test_the_existing_flags_keep_their_names():
    def flags(parse, argv):
        ap = argparse.ArgumentParser()
        parse(ap)
        return {s for a in ap._actions for s in a.option_strings}
    assert flags(C.add_condition_flags, []) >= {
        "--seed", "--threshold", "--noise", "--fov", "--length", "--initial-objects", "--strategy",
        "--decision-time-mode", "--decision-time", "--search", "--depth-plane"}
    assert flags(lambda ap: C.add_condition_flags(ap, sweep=True), []) >= {
        "--threshold", "--noise", "--fov", "--length", "--initial-objects", "--decision-time-mode",
        "--decision-time-s", "--search", "--depth-plane"}


def test_the_world_takes_its_conditions_from_a_message_by_the_table():
    """The simulator resets its world with the conditions of a message (sim_node): the world's
    fields among them, each of its table type, the table's defaults being the world's."""
    from gaze_sim import world as W
    msg = _msg(seed=7, initial_objects=2, depth_plane="mid_height", decision_time_mode="")
    given = W.TrialConditions.fields_of(conditions_of_msg(msg))
    assert given == {"seed": 7, "threshold": 0.01, "noise_factor": 1.0, "fov_horizontal": math.radians(60),
                     "fov_vertical": math.radians(40), "trial_length": 300.0, "initial_objects": 2,
                     "depth_plane": "mid_height", "duration_cv": 0.0}
    assert W.TrialConditions.make(**given) == W.TrialConditions(seed=7, initial_objects=2, depth_plane="mid_height")
    world = vars(W.TrialConditions())
    assert all(world[e.name] == e.default for e in table.TABLE if e.name in world)
