"""ros2lite: the everyday ``ros2`` graph verbs without ros2cli (graph_cli), bags (bag_cli)."""
