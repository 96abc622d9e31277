"""The console scripts of this package's nodes: each hears SIGINT from its first import
(:mod:`gaze_common.early_stop`), before the node's own modules load."""
from gaze_common.early_stop import entry

perception = entry("perception.perception_node:main")
