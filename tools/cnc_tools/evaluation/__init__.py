"""The evaluation matrix (every law on every standard test, without ROS) and its report."""
