"""rerun_logger node: records the whole graph to a rerun .rrd and/or a live viewer, in sim time.

Subscribes  /trial/conditions (latched)   /ground_truth        /gaze/state
            /camera/detections            /camera/image_raw    /camera/camera_info
            /visual_memory/beliefs        /gaze/decision       /score (latched)
            /<arm>_arm/status             /<arm>_arm/option_outcome      /joint_states
            /gaze/discovery_map (search:=map; drawn by gaze_experiments.discovery_log)

The conversion to rerun archetypes and the entity paths are in
:mod:`gaze_experiments.scene_log`; this module is the ROS wiring. One recording per
process; each trial is a subtree ``trial_<id>/`` (sim time restarts with every trial).
The simulator renders eye images and publishes ground truth only while someone
subscribes: this node does (images only if image_every_n > 0).

Parameters  output         .rrd file to write ('' = none)
            connect        rerun+http://127.0.0.1:PORT/proxy of a viewer started with
                           `rerun --serve-web --bind 127.0.0.1 ...` ('' = none); loopback only
            image_every_n  log every Nth eye image (0: no images, and no subscription)
            particles_max  particles logged per entity (strided subsample; 0: none)
            image_jpeg_quality  JPEG quality of logged images (0: raw RGB)
            belief_period_s     sim s between logged belief sets (new fixations always logged)
            robot          draw the iCub (its URDF from the installed model, moved by /joint_states)

Run with ``tools/trial --record trial.rrd`` or
``ros2run gaze_experiments rerun_logger --ros-args -p output:=trial.rrd``.
"""
import ipaddress
import os
import time
from urllib.parse import urlsplit

from gaze_interfaces import msg as M
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image

from gaze_common.graphnode import GraphNode
from gaze_common.params import Param, declare_and_validate
from gaze_common.rosnode import ParameterError, run_node
from gaze_common.vocabulary import SIDES

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
APPLICATION_ID = "gaze_allocation"


def check_connect_url(url):
    """None if ``url`` is '' or a rerun+http(s) URL to a loopback host, else the reason."""
    if url == "":
        return None
    try:
        parts = urlsplit(url)
        port = parts.port
    except ValueError as err:
        return f"not a URL ({err})"
    if parts.scheme not in ("rerun+http", "rerun+https"):
        return "must be a rerun+http://127.0.0.1:PORT/proxy URL"
    host = parts.hostname or ""
    if host != "localhost":
        try:
            loopback = ipaddress.ip_address(host).is_loopback
        except ValueError:
            loopback = False
        if not loopback:
            return f"host {host!r} is not loopback: only 127.0.0.1, ::1 or localhost are allowed"
    if port is None:
        return "needs an explicit port (the viewer's --port)"
    return None


def check_output(path):
    if path == "":
        return None
    parent = os.path.dirname(os.path.abspath(path)) or "."
    if not os.path.isdir(parent):
        return f"folder {parent} does not exist"
    if not path.endswith(".rrd"):
        return "must end with .rrd"
    return None


PARAMS = [
    Param("output", "", "path of the .rrd to write ('' = none)", read_only=True, check=check_output),
    Param("connect", "", "rerun+http://127.0.0.1:PORT/proxy of a live viewer ('' = none; loopback only)",
          read_only=True, check=check_connect_url),
    Param("image_every_n", 1, "log every Nth eye image (0: none)", 0, 1000, read_only=True),
    Param("particles_max", 100, "particles logged per entity (0: none)", 0, 100000),
    Param("image_jpeg_quality", 80, "JPEG quality of logged eye images (0: raw RGB)", 0, 100),
    Param("belief_period_s", 0.5, "sim s between logged belief sets (new fixations always logged)",
          0.0, 60.0),
    Param("robot", True, "draw the iCub from its URDF, moved by /joint_states (its meshes are "
          "logged once per trial)", read_only=True),
]


class RerunLoggerNode(GraphNode):
    def __init__(self):
        super().__init__("rerun_logger")
        p = declare_and_validate(self, PARAMS)
        if not p["output"] and not p["connect"]:
            raise ParameterError("rerun_logger: set parameter 'output' (a .rrd path) and/or "
                                 "'connect' (rerun+http://127.0.0.1:PORT/proxy): nothing to log to")
        import rerun as rr

        from gaze_experiments.scene_log import SceneLog
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"gaze-{os.getpid()}-{time.time_ns()}")
        # Sim time only: no wall-clock or tick timelines.
        self.rec.set_log_time_enabled(False)
        self.rec.set_log_tick_enabled(False)
        sinks = []
        if p["output"]:
            sinks.append(rr.FileSink(os.path.abspath(p["output"])))
        if p["connect"]:
            sinks.append(rr.GrpcSink(p["connect"]))
        self.rec.set_sinks(*sinks)
        self._closed = False
        self._robot_dir = None
        urdf = None
        if p["robot"]:
            import tempfile

            from gaze_common.robot_description import viewer_urdf_text
            # rerun's loader reads a file; the meshes it names stay in the installed package.
            self._robot_dir = tempfile.TemporaryDirectory(prefix="gaze-robot-")
            urdf = os.path.join(self._robot_dir.name, "icub_reduced.urdf")
            with open(urdf, "w", encoding="utf-8") as fh:
                fh.write(viewer_urdf_text())
        self.scene = SceneLog(self.rec, particles_max=p["particles_max"], image_every_n=p["image_every_n"],
                              jpeg_quality=p["image_jpeg_quality"], belief_period_s=p["belief_period_s"],
                              robot_urdf=urdf)
        # After the set, not on it: rclpy runs the newest on-set callback first, so a
        # wrong-typed value would reach the scene before declare_and_validate refused it.
        self.add_post_set_parameters_callback(self._on_params)

        sub = self.create_subscription
        sub(M.TrialConditions, "/trial/conditions", self._guard(self.scene.on_conditions), LATCHED)
        sub(M.Score, "/score", self._guard(self.scene.on_score), LATCHED)
        sub(M.GroundTruth, "/ground_truth", self._guard(self.scene.on_ground_truth), 10)
        sub(M.GazeState, "/gaze/state", self._guard(self.scene.on_gaze_state), 10)
        sub(M.Detections, "/camera/detections", self._guard(self.scene.on_detections), 10)
        sub(M.Beliefs, "/visual_memory/beliefs", self._guard(self.scene.on_beliefs), 10)
        sub(M.GazeDecision, "/gaze/decision", self._guard(self.scene.on_decision), 10)
        from gaze_experiments.discovery_log import DiscoveryMapLog
        self.discovery = DiscoveryMapLog(self.scene)
        sub(M.DiscoveryMap, "/gaze/discovery_map", self._guard(self.discovery.on_discovery_map), 2)
        for arm in SIDES:
            sub(M.ArmStatus, f"/{arm}_arm/status", self._guard(self.scene.on_arm_status), 10)
            sub(M.OptionOutcome, f"/{arm}_arm/option_outcome", self._guard(self.scene.on_option_outcome), 10)
        if p["robot"]:
            from sensor_msgs.msg import JointState
            sub(JointState, "/joint_states", self._guard(self.scene.on_joint_states), 10)
        if p["image_every_n"] > 0:
            sub(CameraInfo, "/camera/camera_info", self._guard(self.scene.on_camera_info), 2)
            sub(Image, "/camera/image_raw", self._guard(self.scene.on_image), 2)
        where = " and ".join(x for x in (p["output"], p["connect"]) if x)
        self.get_logger().info(f"recording to {where} (images every {p['image_every_n']}, "
                               f"{p['particles_max']} particles per entity)")

    def _on_params(self, params):
        """Apply the parameters just set (and validated) to the scene log."""
        for prm in params:
            if prm.name == "particles_max":
                self.scene.particles_max = int(prm.value)
            elif prm.name == "image_jpeg_quality":
                self.scene.jpeg_quality = int(prm.value)
            elif prm.name == "belief_period_s":
                self.scene.belief_period_s = float(prm.value)

    def _guard(self, handler):
        """A malformed message is logged and skipped: the recording goes on."""
        name = handler.__name__

        def callback(msg):
            if self._closed:
                return
            try:
                handler(msg)
            except (ValueError, TypeError, IndexError) as err:
                self.get_logger().warning(f"{name}: message skipped: {err}", throttle_duration_sec=5.0)
        return callback

    def close(self):
        """Flush and close the recording (run_node calls this on SIGINT/SIGTERM before destroy)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.rec.flush(timeout_sec=10.0)
        finally:
            self.rec.disconnect()
            if self._robot_dir is not None:
                self._robot_dir.cleanup()
        counts = ", ".join(f"{k} {v}" for k, v in sorted(self.scene.counts.items()))
        print(f"[rerun_logger] recording closed: {counts}", flush=True)


def main(args=None):
    return run_node(RerunLoggerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
