"""The discovery map in rerun (gaze_experiments/discovery_log.py), from plain messages."""
from types import SimpleNamespace as NS

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from gaze_experiments import scene_log as S  # noqa: E402
from gaze_experiments.discovery_log import DiscoveryMapLog, map_cells  # noqa: E402


def dmap(trial, t, expected):
    e = np.asarray(expected, dtype=float)          # (nx, ny)
    sec = int(t)
    return NS(header=NS(stamp=NS(sec=sec, nanosec=int(round((t - sec) * 1e9)))), trial_id=trial,
              origin_x=0.12, origin_y=-0.45, cell_size=0.01, table_z=-0.12, nx=e.shape[0],
              ny=e.shape[1], expected_objects=e.ravel().tolist(), age=[-1.0] * e.size,
              expected_right=float(e[:, : e.shape[1] // 2].sum()),
              expected_left=float(e[:, e.shape[1] // 2:].sum()))


def test_cells_with_expected_objects_are_drawn_where_they_are():
    centres, half, colours = map_cells(dmap(1, 0.0, [[0.0, 0.01, 0.0], [0.0, 0.0, 0.001]]),
                                       full_per_m2=100.0)
    # cell [0, 1] and [1, 2]: centres at origin + (i + 0.5) * 1 cm, 2 mm above the table
    np.testing.assert_allclose(centres, [[0.125, -0.435, -0.118], [0.135, -0.425, -0.118]])
    np.testing.assert_allclose(half[0], [0.005, 0.005, 0.0005])
    # 0.01 objects per cm^2 = 100 per m^2: full red; 0.001: a tenth of the way
    assert tuple(colours[0]) == (230, 30, 20, 230)
    assert tuple(colours[1]) == (252, 210, 56, 68)         # 255 - 25 * 0.1 = 252.5, to even


def test_a_malformed_map_is_refused():
    m = dmap(1, 0.0, [[0.1, 0.2]])
    m.nx = 3
    with pytest.raises(ValueError):
        map_cells(m)


def test_maps_are_logged_in_the_trials_subtree_at_sim_time(tmp_path):
    path = tmp_path / "m.rrd"
    rec = rr.RecordingStream("gaze_allocation_test", recording_id="unit")
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    rec.set_sinks(rr.FileSink(str(path)))
    log = DiscoveryMapLog(S.SceneLog(rec, send_blueprints=False))
    log.on_discovery_map(dmap(2, 1.5, [[0.0, 0.01], [0.02, 0.0]]))
    log.on_discovery_map(dmap(2, 3.0, [[0.0, 0.0], [0.0, 0.0]]))     # nothing left: cleared
    log.on_discovery_map(dmap(0, 3.0, [[0.1, 0.0], [0.0, 0.0]]))     # no trial: not drawn
    rec.flush(timeout_sec=10.0)
    rec.disconnect()
    times = {}
    for chunk in RrdReader(str(path)).store().stream():
        batch = chunk.to_record_batch()
        p = batch.schema.metadata[b"rerun:entity_path"].decode()
        if S.TIMELINE in batch.schema.names:
            ns = batch.column(S.TIMELINE).cast("int64").to_pylist()
            times.setdefault(p, []).extend(v * 1e-9 for v in ns)
    assert sorted(times["/trial_2/world/discovery_map"]) == pytest.approx([1.5, 3.0])
    assert sorted(times["/trial_2/search/expected/left"]) == pytest.approx([1.5, 3.0])
    assert not any(p.startswith("/trial_0") for p in times)
    assert log.scene.counts["discovery_maps"] == 2
