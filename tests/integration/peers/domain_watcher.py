"""A foreign node on this process's ROS domain: it sits there, and on SIGINT prints every
other node name it saw in the domain meanwhile (one per line) and exits 0. The sweep
tests put it where a sweep worker would go, to show the worker leaves the domain alone."""
import signal
import sys

from gaze_common.ros_env import ensure_localhost

ensure_localhost()
import rclpy  # noqa: E402

rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
node = rclpy.create_node("domain_watcher")
seen = set()
stop = []
signal.signal(signal.SIGINT, lambda *_: stop.append(1))
print("up", flush=True)
while not stop:
    rclpy.spin_once(node, timeout_sec=0.02)
    seen |= {n for n, _ in node.get_node_names_and_namespaces()} - {"domain_watcher"}
for name in sorted(seen):
    print(name, flush=True)
node.destroy_node()
rclpy.shutdown()
sys.exit(0)
