"""Jobs on the graph: the main job and its recording, identification, tuning, re-runs."""
