"""rosbag2 bags without rosbag2_py: record, play, read, and the report of a recorded run."""
