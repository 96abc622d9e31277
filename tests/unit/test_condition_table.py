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


@pytest.mark.parametrize("mapping,key", PINNED, ids=[k for _, k in PINNED])
def test_trial_keys_are_the_ones_sweeps_resume_by(mapping, key):
    assert trial_key(make_conditions(mapping)) == key
