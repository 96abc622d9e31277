"""search:=map on the real graph: a trial places objects, the arbiter searches on value and
publishes its discovery map; with the raster it keeps none."""
import math

import numpy as np

import graphprobe
from procs import Graph, spin_until


def test_a_trial_with_the_map_search_places_objects(ros_node, logdir):
    from gaze_interfaces.msg import DiscoveryMap, TrialConditions
    probe = graphprobe.Probe(ros_node)
    maps, conditions = [], []
    ros_node.create_subscription(DiscoveryMap, "/gaze/discovery_map", maps.append, 10)
    ros_node.create_subscription(TrialConditions, "/trial/conditions", conditions.append,
                                 graphprobe.LATCHED)
    graph = Graph(logdir)
    try:
        graph.wait_visible(ros_node)
        trial = probe.reset(trial_length=60.0, search="map", fov_horizontal=math.radians(25),
                            fov_vertical=math.radians(20))
        score = probe.final_score(trial, timeout=300.0)
        spin_until(ros_node, lambda: False, 0.5)          # the last decisions in flight
        raster = probe.reset(trial_length=15.0)            # the raster keeps no map
        probe.final_score(raster, timeout=120.0)
        spin_until(ros_node, lambda: False, 0.5)
    finally:
        codes = graph.stop()
    decisions = [d for d in probe.decisions if d.trial_id == trial]
    mine = [m for m in maps if m.trial_id == trial]
    searching = [d for d in decisions if d.searching]
    looking = [d for d in decisions if not d.searching]
    print(f"map search: {score.placed_correct} placed, {len(decisions)} decisions, "
          f"{len(searching)} searching, {len(mine)} maps")
    assert [c.search for c in conditions if c.trial_id == trial] == ["map"]
    assert score.placed_correct >= 1 and score.placed_wrong == 0 and score.hold_timeouts == 0, \
        graph.outputs()
    # the search competes with the perceptual actions: both happen, and a search decision
    # says what it was worth to each arm
    assert searching and looking, (len(searching), len(looking))
    assert all(len(d.search_gains) == len(d.arms) for d in decisions if d.search_gains)
    assert any(d.ms_f in ("right", "left") and d.search_gains
               and max(d.search_gains) > 0 for d in searching)
    # one map per reached fixation, the table's grid, values that shrink where it looked
    assert len(mine) >= 0.8 * score.fixations, (len(mine), score.fixations)
    m = mine[-1]
    assert (m.nx, m.ny) == (40, 90) and len(m.expected_objects) == len(m.age) == 3600
    e = np.asarray(m.expected_objects)
    assert np.all(e >= 0) and math.isclose(float(e.sum()), m.expected_right + m.expected_left,
                                           rel_tol=1e-4, abs_tol=1e-6)
    assert all((np.asarray(x.age) == 0.0).any() for x in mine)     # the cells of that view
    assert not [x for x in maps if x.trial_id == raster]
    assert not any(d.search_gains for d in probe.decisions if d.trial_id == raster)
    assert all(c == 0 for c in codes.values()), graph.outputs()
