"""The eye-hand measures (gaze_experiments.eye_hand) on constructed event sequences: a
gaze that leads the hand, one that lags it, a missed landmark, an exit at the contact
event, and the shares of fixation time. No ROS."""
import pytest

from gaze_experiments.eye_hand import measure, read_digest_events, summary

OBJ, CONT, ELSE = (0.30, -0.10), (0.26, -0.30), (0.40, 0.30)


def fixate(t, xy):
    return f"fixate {t!r} {xy[0]!r} {xy[1]!r} -0.12"


def option(t, side, name, xy, entity):
    return f"option {t!r} {side} {name} {xy[0]!r} {xy[1]!r} 0.0 {entity}"


def outcome(t, side, name, target, grasped=0, placed=0, success=True):
    return f"outcome {t!r} {side} {name} {success} {target} {grasped} {placed} 0"


def trial(*events):
    return read_digest_events(["trial 1 seed 1000 digest ab", *events])[0]


def test_gaze_that_leads_the_hand_and_leaves_at_the_grasp():
    tr = trial(fixate(1.0, OBJ),                               # lands at 1.5
               option(2.0, "right", "moveToObject", OBJ, 5), outcome(4.0, "right", "moveToObject", 5),
               option(4.0, "right", "graspObject", OBJ, 5), outcome(5.0, "right", "graspObject", 5, grasped=5),
               fixate(5.0, ELSE))                              # leaves as the grasp completes
    r = measure(tr, gaze_travel_s=0.5)
    (reach,) = r.reaches
    assert reach.visited and reach.landmark == "object" and reach.entity == 5
    assert reach.lead_s == pytest.approx(2.5) and reach.lag_s is None
    (grasp,) = r.contacts
    assert grasp.event == "grasp" and grasp.entity == 5 and grasp.t == 5.0
    assert grasp.exit_s == pytest.approx(0.0)                  # the exit locked to the contact


def test_gaze_that_stays_on_after_the_contact_and_a_refixation_does_not_leave():
    tr = trial(fixate(1.0, OBJ),
               option(2.0, "right", "moveToObject", OBJ, 5), outcome(4.0, "right", "moveToObject", 5),
               option(4.0, "right", "graspObject", OBJ, 5), outcome(5.0, "right", "graspObject", 5, grasped=5),
               fixate(5.5, (OBJ[0] + 0.01, OBJ[1])),           # the same landmark again
               fixate(7.0, ELSE))
    (grasp,) = measure(tr, gaze_travel_s=0.5).contacts
    assert grasp.on_landmark and grasp.exit_s == pytest.approx(2.0)


def test_gaze_that_lags_the_hand():
    tr = trial(option(10.0, "left", "moveToObject", (0.30, 0.15), 6), outcome(12.0, "left", "moveToObject", 6),
               fixate(12.5, (0.30, 0.15)), fixate(14.0, ELSE))  # lands 1 s after the hand
    (reach,) = measure(tr, gaze_travel_s=0.5).reaches
    assert not reach.visited and reach.lead_s is None and reach.lag_s == pytest.approx(1.0)


def test_a_missed_landmark_and_a_release_never_watched():
    tr = trial(fixate(5.0, ELSE),
               option(6.0, "right", "moveToContainer", CONT, 1), outcome(8.0, "right", "moveToContainer", 1),
               option(8.0, "right", "releaseObject", CONT, 1), outcome(9.0, "right", "releaseObject", 1, placed=5))
    r = measure(tr, gaze_travel_s=0.5)
    (reach,) = r.reaches
    assert reach.landmark == "container" and not reach.visited and reach.lag_s is None
    (release,) = r.contacts
    assert release.event == "release" and release.entity == 5
    assert not release.on_landmark and release.exit_s is None


def test_gaze_that_left_before_the_contact_has_a_negative_exit():
    tr = trial(option(6.0, "right", "moveToContainer", CONT, 1), fixate(6.0, CONT),
               outcome(8.0, "right", "moveToContainer", 1), fixate(8.0, ELSE),
               option(8.0, "right", "releaseObject", CONT, 1), outcome(9.0, "right", "releaseObject", 1, placed=5))
    r = measure(tr, gaze_travel_s=0.5)
    assert r.reaches[0].visited and r.reaches[0].lead_s == pytest.approx(1.5)
    assert r.contacts[0].exit_s == pytest.approx(-1.0)        # left at 8.0, released at 9.0


def test_a_failed_grasp_is_no_contact_event():
    tr = trial(option(2.0, "right", "moveToObject", OBJ, 5), outcome(4.0, "right", "moveToObject", 5),
               option(4.0, "right", "graspObject", OBJ, 5), outcome(5.0, "right", "graspObject", 5, success=False))
    assert measure(tr).contacts == []


def test_shares_of_fixation_time_on_current_next_and_elsewhere():
    # 0-10 s: the right arm reaches for the object (current); 2-4 s gaze is on it, 4-6 s
    # on the container it goes to next, 6-10 s elsewhere (travel 0 for round numbers)
    tr = trial(option(0.0, "right", "moveToObject", OBJ, 5), fixate(2.0, OBJ), fixate(4.0, CONT),
               fixate(6.0, ELSE), outcome(10.0, "right", "moveToObject", 5),
               option(10.0, "right", "moveToContainer", CONT, 1), outcome(12.0, "right", "moveToContainer", 1))
    share = measure(tr, gaze_travel_s=0.0).share
    assert share == pytest.approx({"current": 2 / 10, "next": 2 / 10, "elsewhere": 6 / 10})


def test_summary_pools_trials():
    tr = trial(fixate(1.0, OBJ),
               option(2.0, "right", "moveToObject", OBJ, 5), outcome(4.0, "right", "moveToObject", 5))
    s = summary([measure(tr, gaze_travel_s=0.5)] * 2)
    assert s["trials"] == 2 and s["reach_object.n"] == 2 and s["reach_object.visited_share"] == 1.0
    assert s["reach_object.lead_s.median"] == pytest.approx(2.5) and s["grasp.n"] == 0


def test_a_malformed_line_names_its_number():
    with pytest.raises(ValueError, match="line 2"):
        read_digest_events(["trial 1 seed 1 digest ab", "fixate x 0.3"])
    with pytest.raises(ValueError, match="before the first trial"):
        read_digest_events(["fixate 1.0 0.3 0.1 0.0"])


@pytest.mark.parametrize("argv,name", [(["f", "--gaze-travel-s", "-1"], "--gaze-travel-s"),
                                       (["f", "--lookback-s", "nan"], "--lookback-s"),
                                       (["f", "--object-radius", "0"], "--object-radius"),
                                       (["f", "--container-radius", "2"], "--container-radius")])
def test_the_cli_refuses_a_bad_number(argv, name, capsys):
    from gaze_experiments.eye_hand import parse_args
    with pytest.raises(SystemExit) as e:
        parse_args(argv)
    assert e.value.code == 2 and name in capsys.readouterr().err


def test_the_cli_prints_a_table_per_file(tmp_path, capsys):
    from gaze_experiments.eye_hand import main
    f = tmp_path / "reward.txt"
    f.write_text("\n".join(["trial 1 seed 1000 digest ab", fixate(1.0, OBJ),
                            option(2.0, "right", "moveToObject", OBJ, 5), outcome(4.0, "right", "moveToObject", 5),
                            ""]))
    assert main([str(f)]) == 0
    out = capsys.readouterr().out
    # the eyes there at 1.2 s, the hand at 4.0 s: a lead of 2.8 s
    assert "| reward | 1 | 1 | 100 % | 2.80 | 0 | - | - | - | - | - | - |" in out, out
    import gzip
    with gzip.open(tmp_path / "reward_gz.txt.gz", "wt") as g:
        g.write(f.read_text())
    assert main([str(tmp_path / "reward_gz.txt.gz")]) == 0
    assert "| reward_gz | 1 | 1 | 100 % | 2.80 |" in capsys.readouterr().out
    bad = tmp_path / "bad.txt"
    bad.write_text("trial 1 seed 1 digest ab\nfixate x\n")
    assert main([str(bad)]) == 1 and "line 2" in capsys.readouterr().err


def test_the_cli_groups_a_sweeps_trials_by_the_rows_strategy(tmp_path, capsys):
    from gaze_experiments.eye_hand import main
    from gaze_experiments.sweep.results import COLUMNS
    events = tmp_path / "events.txt"
    lines = []
    for digest, lead_at in (("aa", 1.0), ("bb", 2.0), ("cc", 3.0)):
        lines += [f"trial 1 seed 1000 digest {digest}", fixate(lead_at, OBJ),
                  option(3.0, "right", "moveToObject", OBJ, 5), outcome(4.0, "right", "moveToObject", 5)]
    events.write_text("\n".join(lines) + "\n")
    rows = tmp_path / "rows.csv"
    rows.write_text(",".join(COLUMNS) + "\n")
    import csv
    with open(rows, "a", newline="") as f:
        w = csv.DictWriter(f, COLUMNS, restval="")
        for digest, strategy in (("aa", "reward"), ("bb", "reward")):
            w.writerow({"digest": digest, "strategy": strategy})
    assert main([str(events), "--rows", str(rows), "--json", "--gaze-travel-s", "0"]) == 0
    out, err = capsys.readouterr()
    (line,) = out.strip().splitlines()
    assert '"file": "reward"' in line and '"trials": 2' in line
    assert "1 trials have no row" in err


def _lead_trial():
    return trial(fixate(1.0, OBJ),
                 option(2.0, "right", "moveToObject", OBJ, 5), outcome(4.0, "right", "moveToObject", 5),
                 option(4.0, "right", "graspObject", OBJ, 5), outcome(5.0, "right", "graspObject", 5, grasped=5),
                 fixate(5.0, ELSE), option(10.0, "left", "moveToObject", (0.30, 0.15), 6),
                 outcome(12.0, "left", "moveToObject", 6), fixate(12.5, (0.30, 0.15)), fixate(14.0, ELSE))


def test_the_figure_is_a_png(tmp_path):
    from gaze_experiments.eye_hand import plot
    r = measure(_lead_trial(), gaze_travel_s=0.5)
    plot({"reward": [r], "random": [r]}, tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_recording_holds_the_lead_on_the_timeline(tmp_path):
    from rerun.chunk import RrdReader

    from gaze_experiments.eye_hand import record
    from gaze_experiments.scene_log import TIMELINE
    tr = _lead_trial()
    record(tr, measure(tr, gaze_travel_s=0.5), tmp_path / "t.rrd")
    got = {}
    for chunk in RrdReader(str(tmp_path / "t.rrd")).store().stream():
        batch = chunk.to_record_batch()
        path = batch.schema.metadata[b"rerun:entity_path"].decode()
        if TIMELINE in batch.schema.names:
            got.setdefault(path, []).extend(v * 1e-9 for v in batch.column(TIMELINE).cast("int64").to_pylist())
    assert got["/eye_hand/lead_s/right"] == [4.0]          # at the hand's arrival
    assert got["/eye_hand/lead_s/left"] == [12.0]          # a lag, drawn below 0
    assert got["/eye_hand/exit_s/right"] == [5.0]          # at the grasp
    assert sorted(got["/eye_hand/fixation"]) == [1.0, 5.0, 12.5, 14.0]


def test_the_doc_block_is_filled_and_the_prose_kept(tmp_path):
    from gaze_experiments.eye_hand import BEGIN, END, update_doc
    doc = tmp_path / "eye-hand.md"
    doc.write_text(f"# Eye-hand\n\nprose before\n\n{BEGIN}\nold\n{END}\n\nprose after\n")
    update_doc(doc, "| a |\n|---|", "Measured by ...")
    text = doc.read_text()
    assert "old" not in text and "prose before" in text and "prose after" in text
    assert f"{BEGIN}\nMeasured by ...\n\n| a |\n|---|\n{END}" in text
    bare = tmp_path / "bare.md"
    bare.write_text("no block here\n")
    with pytest.raises(ValueError, match="no <!-- eye_hand:begin -->"):
        update_doc(bare, "t", "p")


def test_an_outcome_listed_after_the_next_option_of_its_time_is_read_first():
    # the digest sorts one time's events by text: "option" comes before "outcome"
    tr = trial(fixate(1.0, OBJ), option(2.0, "right", "moveToObject", OBJ, 5),
               option(4.0, "right", "graspObject", OBJ, 5), outcome(4.0, "right", "moveToObject", 5),
               option(5.0, "right", "moveToContainer", CONT, 1), outcome(5.0, "right", "graspObject", 5, grasped=5))
    reach, grasp = tr.options[0], tr.options[1]
    assert (reach.option, reach.t_end, reach.success) == ("moveToObject", 4.0, True)
    assert (grasp.option, grasp.t_end, grasp.grasped) == ("graspObject", 5.0, 5)
    assert tr.options[2].t_end is None
