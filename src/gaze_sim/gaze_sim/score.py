"""The trial's /score, ROS-free: its fields (the world's tally, the latencies, the lockstep's
counts, the trial digest, the real-time factor), and when it is due: on change (the node
also publishes it at ``score_rate_hz`` and at a trial's start and end)."""
import numpy as np


def score_fields(trial_id, running, world, gaze_latency, arm_latency, fixations, options_executed,
                 lockstep_on, lockstep, digest, wall_s, arm_response_latency=()):
    """The fields of the Score message (its header aside). ``world``: the gaze_sim.world.TableWorld;
    ``gaze_latency``: sim s from each fixation reached to the next fixation started;
    ``arm_latency``: from each outcome to the arm's next option (an arm that waits for an object
    to appear counts the wait); ``arm_response_latency``: from each decision point to the option
    started that answers it (ExecuteOption.decision_seq; the graph's own delay);
    ``lockstep``: its gaze_sim.lockstep.Lockstep (``lockstep_on``: the node's ``lockstep``
    parameter); ``digest``: the trial's TrialDigest; ``wall_s``: wall s since the trial began."""
    s = world.score
    g, a = gaze_latency, arm_latency
    return dict(trial_id=trial_id, running=running, elapsed=float(world.t),
                trial_length=float(world.conditions.trial_length),
                placed_correct=s.correct, placed_wrong=s.wrong, dropped=s.drops,
                spawned=s.spawned, spawns_skipped=s.spawn_skipped,
                gaze_latency_mean=float(np.mean(g)) if g else 0.0,
                gaze_latency_max=float(np.max(g)) if g else 0.0,
                arm_latency_mean=float(np.mean(a)) if a else 0.0,
                arm_latency_max=float(np.max(a)) if a else 0.0,
                arm_response_latency_mean=float(np.mean(arm_response_latency)) if len(arm_response_latency) else 0.0,
                arm_response_latency_max=float(np.max(arm_response_latency)) if len(arm_response_latency) else 0.0,
                fixations=fixations, options_executed=options_executed,
                real_time_factor=float(world.t / wall_s) if wall_s > 0 else 0.0,
                lockstep=bool(lockstep_on), hold_timeouts=lockstep.hold_timeouts,
                decision_points=lockstep.seq, resends=lockstep.resends,
                digest=digest.hexdigest(),
                longest_wait_right=float(s.longest_wait["right"]),
                longest_wait_left=float(s.longest_wait["left"]))


class ScoreChanges:
    """Whether the score has changed since it was last published."""

    def __init__(self):
        self.key = None

    def reset(self):
        self.key = None

    def due(self, trial_id, running, s, force=False):
        """Publish now? Always with ``force``, else when the trial or ``s`` (the world's Score
        tally) changed since the last True."""
        key = (trial_id, running, s.correct, s.wrong, s.drops, s.spawned, s.spawn_skipped)
        if force or key != self.key:
            self.key = key
            return True
        return False
