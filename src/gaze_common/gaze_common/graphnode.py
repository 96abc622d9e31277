"""Base class of the graph's nodes (except the simulator, which is the clock source).

The graph runs on sim time, so ``use_sim_time`` defaults to true here unless the
user set it (``-p use_sim_time:=false`` for a real robot with real time). rclpy
lets constructor overrides beat command-line ones, so the default is applied
after construction, only when the command line and parameter files were silent.
"""
from rclpy.node import Node
from rclpy.parameter import Parameter


class GraphNode(Node):
    def __init__(self, name, **kwargs):
        super().__init__(name, **kwargs)
        given = getattr(self, "_parameter_overrides", {})
        if "use_sim_time" not in given:
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])

    def now_s(self) -> float:
        """The node's time in seconds (sim time on the graph)."""
        return self.get_clock().now().nanoseconds * 1e-9
