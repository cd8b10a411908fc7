"""
Evaluation: the scorecard (pure metrics), the eval runner, the pictures and ``cw-safety eval``.

``scorecard`` is pure (numpy/scipy/motmetrics, no rclpy): it scores a recording of the graph's
outputs against the simulator's ground truth. ``runner`` runs the simulator and the node graph
through the bring-up and records; ``plots`` draws; ``command`` is the CLI.
"""
