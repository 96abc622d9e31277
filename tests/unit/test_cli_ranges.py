"""Every command line of the project refuses a bad number (exit status 2, the flag named on
stderr) before it starts anything, and still takes a good one (gaze_common.cli_types).

No ROS: the parsers run in-process. The bench scripts are imported from bench/ (with
GAZE_ROOT set, so ``_environment`` does not re-run them), gaze_offline's commands from
src/ by file (the installed copy may be older), tools/trial up to its own checks. Where a
trial condition's range is make_conditions' to check (run_trial, the sweep's condition
flags), main must turn its error into exit 2 with the reason, which names the condition.
"""
import argparse
import ast
import importlib
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

from gaze_common import cli_types
from gaze_experiments import fig3, run_trial
from gaze_experiments.sweep import cli as sweep_cli
from ros2lite.graph_cli import build_parser as ros2lite_parser

ROOT = Path(__file__).resolve().parents[2]


def refused(parse, argv, capsys, name):
    """``parse(argv)`` exits with status 2 and names ``name`` on stderr."""
    with pytest.raises(SystemExit) as exc:
        parse(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2, err
    assert name in err, err


def cases(*specs):
    """pytest params of 'ARGS... | NAME' specs (NAME: the flag the message must name)."""
    out = []
    for spec in specs:
        args, _, name = spec.partition(" | ")
        out.append(pytest.param(args.split(), name, id=spec))
    return out


# -- the helpers themselves ------------------------------------------------------------

def test_types_parse_good_values_and_say_what_they_want():
    assert cli_types.positive_int("3") == 3 and cli_types.nonnegative_float("0") == 0.0
    assert cli_types.condition("initial_objects")("20") == 20
    assert cli_types.list_of(cli_types.positive_int, sep="x", count=2)("1600x900") == [1600, 900]
    assert cli_types.list_of(cli_types.finite_float)("0.01, ,0.02") == [0.01, 0.02]
    for parse, text, message in (
            (cli_types.positive_int, "0", "must be an integer >= 1, got '0'"),
            (cli_types.positive_int, "1.5", "must be an integer >= 1, got '1.5'"),
            (cli_types.nonnegative_int, "-1", "must be an integer >= 0, got '-1'"),
            (cli_types.positive_float, "0", "must be a number > 0, got '0'"),
            (cli_types.nonnegative_float, "nan", "must be a number >= 0, got 'nan'"),
            (cli_types.finite_float, "inf", "must be a number, got 'inf'"),
            (cli_types.int_in(0, 232), "233", "must be an integer in [0, 232], got '233'"),
            (cli_types.float_in(0.0, 1.0, high_open=True), "1", "must be a number in [0, 1), got '1'"),
            (cli_types.condition("seed"), "-1", "in [0, 2147483647], got '-1'"),
            (cli_types.condition("trial_length"), "0.5", "must be a number in [1, 36000], got '0.5'"),
            (cli_types.list_of(cli_types.finite_float), " , ", "at least one value"),
            (cli_types.list_of(cli_types.finite_float), "0.01,x", "must be a number, got 'x' (in '0.01,x')"),
            (cli_types.list_of(cli_types.positive_int, sep="x", count=2), "1600", "2 values separated by 'x'")):
        with pytest.raises(argparse.ArgumentTypeError) as exc:
            parse(text)
        assert message in str(exc.value), (text, str(exc.value))


def test_the_simulator_ranges_the_sweep_checks_are_the_simulators():
    """--rtf and --hold-timeout go to gaze_sim's parameters: the same ranges (read from the
    node's source, which imports rclpy)."""
    tree = ast.parse((ROOT / "src/gaze_sim/gaze_sim/sim_node.py").read_text())
    ranges = {node.args[0].value: (ast.literal_eval(node.args[3]), ast.literal_eval(node.args[4]))
              for node in ast.walk(tree) if isinstance(node, ast.Call)
              and getattr(node.func, "id", None) == "Param" and len(node.args) >= 5}
    assert ranges["real_time_factor"] == sweep_cli.RTF_RANGE
    assert ranges["hold_timeout_s"] == sweep_cli.HOLD_TIMEOUT_RANGE


# -- sweep -------------------------------------------------------------------------------

SWEEP = ["--out", "x.csv"]


@pytest.mark.parametrize("argv,name", cases(
    "--jobs 0 | --jobs", "--jobs -1 | --jobs", "--trials 0 | --trials", "--trials -1 | --trials",
    "--trials nan | --trials", "--base-seed -1 | --base-seed", "--base-seed 2147483648 | --base-seed",
    "--threshold abc | --threshold", "--threshold nan | --threshold", "--threshold , | --threshold",
    "--noise inf | --noise", "--noise 1,x | --noise", "--fov , | --fov", "--strategies , | --strategies",
    "--search , | --search", "--depth-plane , | --depth-plane", "--decision-time-mode , | --decision-time-mode",
    "--length x | --length", "--initial-objects 1.5 | --initial-objects", "--decision-time-s x | --decision-time-s",
    "--rtf -1 | --rtf", "--rtf nan | --rtf", "--rtf 1001 | --rtf", "--domain-base -1 | --domain-base",
    "--domain-base 233 | --domain-base", "--hold-timeout 0 | --hold-timeout", "--hold-timeout 601 | --hold-timeout",
    "--max-attempts 0 | --max-attempts", "--progress-every -1 | --progress-every",
    "--progress-every nan | --progress-every"))
def test_sweep_refuses_a_bad_number(argv, name, capsys):
    refused(sweep_cli.parse_args, SWEEP + argv, capsys, name)


@pytest.mark.parametrize("argv,name", cases(
    "--length 0 | trial_length", "--length nan | trial_length", "--initial-objects -1 | initial_objects",
    "--initial-objects 21 | initial_objects", "--decision-time-s -1 | decision_time_s",
    "--threshold 0.01,0.5 | threshold", "--noise 0.5 | noise_factor", "--fov 1x1 | fov_horizontal",
    "--base-seed 2147483647 --trials 2 | seed"))
def test_sweep_refuses_a_bad_condition_with_exit_2(argv, name, tmp_path, capsys):
    # --address without --backend ray: refused before any worker starts, should a bad
    # condition ever get through
    code = sweep_cli.main(["--out", str(tmp_path / "rows.csv"), "--address", "127.0.0.1:1", *argv])
    err = capsys.readouterr().err
    assert code == 2 and name in err and "--address" not in err, err


def test_sweep_takes_good_numbers():
    a = sweep_cli.parse_args(SWEEP + "--jobs 1 --trials 3 --base-seed 0 --rtf 0 --domain-base 232 "
                             "--hold-timeout 0.05 --max-attempts 1 --progress-every 0 --threshold 0.01,0.02 "
                             "--noise 1 --fov 60x40,25x20 --strategies reward,random".split())
    assert (a.jobs, a.trials, a.base_seed, a.rtf, a.domain_base) == (1, 3, 0, 0.0, 232)
    assert (a.hold_timeout, a.max_attempts, a.progress_every) == (0.05, 1, 0.0)
    assert a.threshold == [0.01, 0.02] and a.noise == [1.0] and a.fov == ["60x40", "25x20"]
    assert a.strategies == ["reward", "random"]
    assert sweep_cli.parse_args(SWEEP).strategies == ["reward", "random", "round_robin"]   # the default
    assert len(sweep_cli.conditions_from_args(a)) == 4


# -- fig3 --------------------------------------------------------------------------------

@pytest.mark.parametrize("argv,name", cases(
    "all --trials 0 | --trials", "rtf-check --trials 0 | --trials", "rtf-check --trials -1 | --trials",
    "all --jobs 0 | --jobs", "all --length 0 | --length", "rtf-check --length 0 | --length",
    "rtf-check --length nan | --length", "all --base-seed -1 | --base-seed", "all --domain-base 233 | --domain-base",
    "rtf-check --rtf -1 | --rtf", "rtf-check --rtf nan | --rtf", "all --strategies reward:0 | --strategies"))
def test_fig3_refuses_a_bad_number(argv, name, capsys):
    refused(fig3.parse_args, argv, capsys, name)


def test_fig3_takes_good_numbers():
    a = fig3.parse_args("rtf-check --trials 2 --length 1 --rtf 0 --jobs 1 --base-seed 0 --domain-base 0".split())
    assert (a.trials, a.length, a.rtf, a.jobs, a.base_seed, a.domain_base) == (2, 1.0, 0.0, 1, 0, 0)
    a = fig3.parse_args("A --trials 1 --length 36000 --strategies reward:3".split())
    assert (a.trials, a.length, a.strategies) == (1, 36000.0, {"reward": 3})


# -- run_trial (the conditions: make_conditions, exit 2 from main) -----------------------

@pytest.mark.parametrize("argv,name", cases(
    "--graph-timeout 0 | --graph-timeout", "--graph-timeout -1 | --graph-timeout",
    "--graph-timeout nan | --graph-timeout", "--seed x | --seed", "--initial-objects 1.5 | --initial-objects",
    "--threshold x | --threshold", "--noise x | --noise", "--length x | --length",
    "--decision-time x | --decision-time"))
def test_run_trial_refuses_a_bad_number(argv, name, capsys):
    refused(run_trial.parse_args, argv, capsys, name)


@pytest.mark.parametrize("argv,name", cases(
    "--seed -1 | seed", "--threshold 0 | threshold", "--threshold nan | threshold", "--noise 0.5 | noise_factor",
    "--fov 1x1 | fov_horizontal", "--length 0 | trial_length", "--initial-objects 21 | initial_objects",
    "--decision-time -1 | decision_time_s"))
def test_run_trial_refuses_a_bad_condition_with_exit_2(argv, name, capsys):
    assert run_trial.main(["--check", *argv]) == 2
    assert name in capsys.readouterr().err


def test_run_trial_takes_good_numbers():
    argv = ("--seed 5 --threshold 0.02 --noise 2 --fov 25x20 --length 30 --initial-objects 0 "
            "--decision-time 0.65 --graph-timeout 1").split()
    assert run_trial.main(["--check", *argv]) == 0
    a = run_trial.parse_args(argv)
    assert (a.seed, a.threshold, a.noise, a.length, a.initial_objects, a.graph_timeout) == (5, 0.02, 2.0, 30.0, 0, 1.0)


# -- tools/trial (--rtf is parsed in bash) -----------------------------------------------

def _trial(*argv):
    # --executor none: a later check of tools/trial's own, so that nothing starts even if
    # the --rtf check let a value through
    r = subprocess.run([str(ROOT / "tools" / "trial"), *argv, "--executor", "none"],
                       capture_output=True, text=True, timeout=60)
    return r.returncode, r.stderr


@pytest.mark.parametrize("rtf", ["-1", "nan", "abc", "1001", ""])
def test_tools_trial_refuses_a_bad_rtf(rtf):
    code, err = _trial("--rtf", rtf)
    assert code == 2 and "--rtf must be" in err, err


def test_tools_trial_takes_a_good_rtf():
    for rtf in ("0", "2.5", "1000"):
        code, err = _trial("--rtf", rtf)
        assert code == 2 and "--rtf" not in err and "--executor must be" in err, err


# -- ros2lite ----------------------------------------------------------------------------

@pytest.mark.parametrize("argv,name", cases(
    "node list --spin-time -1 | --spin-time", "node info /n --timeout 0 | --timeout",
    "param get /n p --timeout nan | --timeout", "topic list --spin-time nan | --spin-time",
    "topic type /t --spin-time -1 | --spin-time", "topic info /t --timeout -1 | --timeout",
    "topic echo /t -n -1 | --count", "topic echo /t --timeout 0 | --timeout",
    "topic echo /t -l -1 | --truncate-length", "topic echo /t --qos-depth 0 | --qos-depth",
    "topic hz /t -w 0 | --window", "topic hz /t -n 0 | --count", "topic hz /t --duration 0 | --duration",
    "topic hz /t --timeout inf | --timeout", "topic pub /t std_msgs/msg/Empty -r 0 | --rate",
    "topic pub /t std_msgs/msg/Empty -r nan | --rate", "topic pub /t std_msgs/msg/Empty -t -1 | --times",
    "topic pub /t std_msgs/msg/Empty -w -1 | --wait-matching-subscriptions",
    "topic pub /t std_msgs/msg/Empty --timeout 0 | --timeout", "topic pub /t std_msgs/msg/Empty -p -1 | --print",
    "topic pub /t std_msgs/msg/Empty --keep-alive -1 | --keep-alive",
    "service call /s std_srvs/srv/Empty --timeout 0 | --timeout", "service call /s std_srvs/srv/Empty -r 0 | --rate",
    "bag record -a --duration 0 | --duration", "bag record -a --duration nan | --duration",
    "bag play b -r 0 | --rate", "bag play b -r -1 | --rate", "bag play b --delay -1 | --delay"))
def test_ros2lite_refuses_a_bad_number(argv, name, capsys):
    refused(ros2lite_parser().parse_args, argv, capsys, name)


# -- gaze_offline (from src/, by file) ---------------------------------------------------

def _offline(name):
    """gaze_offline.<name> of the source tree, under a name of its own (the installed
    gaze_offline may be imported already)."""
    key = f"_src_gaze_offline_{name}"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, ROOT / "src/gaze_offline/gaze_offline" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module           # dataclasses look their module up there
        spec.loader.exec_module(module)
    return sys.modules[key]


@pytest.mark.parametrize("argv,name", cases(
    "--seed -1 | --seed", "--fix-nx 0 | --fix-nx", "--fix-ny -1 | --fix-ny", "--obj-spacing 0 | --obj-spacing",
    "--max-per-frame 0 | --max-per-frame", "--holdout 1 | --holdout", "--holdout -0.1 | --holdout",
    "--holdout nan | --holdout", "--only-fixations -1 | --only-fixations", "--only-fixations , | --only-fixations",
    "--only-fixations 1,a | --only-fixations", "--quick --only-fixations 0,12 | --only-fixations",
    "--cov-floor-m 0 | --cov-floor-m"))
def test_calibrate_refuses_a_bad_number(argv, name, capsys):
    refused(_offline("calibrate").parse_args, argv, capsys, name)


def test_calibrate_takes_good_numbers():
    argv = "--quick --seed 0 --holdout 0 --only-fixations 0,11 --cov-floor-m 0.002".split()
    a = _offline("calibrate").parse_args(argv)
    assert (a.seed, a.holdout, a.only_fixations, a.cov_floor_m) == (0, 0.0, [0, 11], 0.002)


@pytest.mark.parametrize("argv,name", cases(
    "--episodes 0 | --episodes", "--seed -1 | --seed", "--threshold 0 | --threshold", "--threshold nan | --threshold",
    "--max-objects 3 | --max-objects", "--progress-every 0 | --progress-every"))
def test_learn_refuses_a_bad_number(argv, name, capsys):
    refused(_offline("learn").parse_args, argv, capsys, name)


# -- bench scripts -----------------------------------------------------------------------

BENCH = {   # script: (the arguments it needs besides, its bad numbers)
    "graph_bench": ([], cases("--length 0 | --length", "--seed -1 | --seed", "--domain 233 | --domain",
                              "--domain -1 | --domain")),
    "trial_cpu": ([], cases("--length nan | --length", "--seed -1 | --seed", "--domain 233 | --domain",
                            "--rate 0 | --rate")),
    "sweep_bench": ([], cases("--trials 0 | --trials", "--length 0 | --length", "--base-seed -1 | --base-seed",
                              "--jobs 0 | --jobs", "--rounds 0 | --rounds", "--domain-base 233 | --domain-base")),
    "rerun_rows": (["rows.csv"], cases("--limit 0 | --limit", "--limit -1 | --limit", "--jobs 0 | --jobs",
                                       "--domain-base -1 | --domain-base")),
    "oracle_bench": ([], cases("--seeds 0 | --seeds", "--base-seed -1 | --base-seed", "--thresholds 0.5 | --thresholds",
                               "--thresholds , | --thresholds", "--thresholds 0.01,x | --thresholds",
                               "--length 0 | --length", "--jobs 0 | --jobs", "--domain-base 233 | --domain-base")),
    "starvation_bench": ([], cases("--threshold 0 | --threshold", "--seeds 0 | --seeds",
                                   "--base-seed -1 | --base-seed", "--length nan | --length", "--jobs 0 | --jobs",
                                   "--domain-base 233 | --domain-base")),
    "digests": (["--out", "x.json"], cases("--domain-base 233 | --domain-base", "--domain-base -1 | --domain-base")),
    "killed_subscriber": ([], cases("--kills 0 | --kills", "--size 0 | --size", "--hz 0 | --hz", "--hz nan | --hz",
                                    "--seed -1 | --seed", "--domain 233 | --domain")),
    "memory_bench": ([], cases("--repeats 0 | --repeats", "--seed -1 | --seed")),
    "sim_bench": ([], cases("--sim-time 0 | --sim-time", "--seed -1 | --seed",
                            "--fixation-period 0 | --fixation-period", "--dt 0 | --dt", "--dt nan | --dt")),
    "search_bench": ([], cases("--scenes 0 | --scenes", "--objects 0 | --objects", "--objects 21 | --objects",
                               "--limit 0 | --limit", "--spawn-period -1 | --spawn-period",
                               "--spawn-length 0 | --spawn-length")),
    "repeated_looks_bench": ([], cases("--seeds 0 | --seeds", "--objects -1 | --objects", "--objects 21 | --objects",
                                       "--looks 0 | --looks")),
    "partial_views_bench": ([], cases("--seeds 0 | --seeds", "--objects 0 | --objects")),
    "perception_bench": ([], cases("--seed -1 | --seed", "--fix-nx 0 | --fix-nx", "--fix-ny 0 | --fix-ny")),
    "obsmodel_bench": ([], cases("--seed -1 | --seed", "--fix-nx 0 | --fix-nx", "--fix-ny -1 | --fix-ny")),
    "rerun_screenshot": ([], cases("--length 0 | --length", "--seed -1 | --seed", "--timeout 0 | --timeout",
                                   "--window-size 1600 | --window-size", "--window-size 0x900 | --window-size")),
    "rerun_web_screenshot": ([], cases("--length 0 | --length", "--seed -1 | --seed", "--size 1600x0 | --size")),
}


@pytest.fixture
def bench(monkeypatch):
    """Import a bench script by name (inside the environment: _environment does nothing)."""
    monkeypatch.setenv("GAZE_ROOT", os.environ.get("GAZE_ROOT", str(ROOT)))
    monkeypatch.syspath_prepend(str(ROOT / "bench"))     # and sys.path as it was afterwards
    return importlib.import_module


@pytest.mark.parametrize("script,argv,name", [pytest.param(s, need + p.values[0], p.values[1], id=f"{s} {p.id}")
                                               for s, (need, ps) in BENCH.items() for p in ps])
def test_bench_script_refuses_a_bad_number(script, argv, name, bench, capsys):
    refused(bench(script).parse_args, argv, capsys, name)


@pytest.mark.parametrize("script", list(BENCH))
def test_bench_script_takes_its_defaults(script, bench):
    bench(script).parse_args(BENCH[script][0])


def test_the_parsers_import_no_rclpy():
    """Parsing a command line starts no ROS: checked in a fresh interpreter (this one may
    have imported rclpy in an earlier test of the same pytest run)."""
    code = ("import sys; sys.path[:0] = [%r, %r, %r, %r]\n"
            "from gaze_common import cli_types\n"
            "from ros2lite.graph_cli import build_parser\n"
            "from gaze_experiments import fig3, run_trial\n"
            "from gaze_experiments.sweep import cli\n"
            "build_parser(); cli.parse_args(['--out', 'x.csv'])\n"
            "print('rclpy' in sys.modules)\n") % tuple(str(ROOT / "src" / p) for p in
                                                   ("gaze_common", "ros2lite", "gaze_experiments", "gaze_offline"))
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "False", run.stdout + run.stderr
