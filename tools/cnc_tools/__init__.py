"""Workspace tools of the CNC stack, installed as the ``cnc`` command.

Subpackages by concern: :mod:`cnc_tools.cli` (the argparse layer), :mod:`cnc_tools.launching`
(workspace, scenario files, the launcher, composed execution, the HAL session),
:mod:`cnc_tools.jobs` (the main job and its recording, identification, tuning, re-runs),
:mod:`cnc_tools.bags` (record, play, read, report, plots), :mod:`cnc_tools.evaluation` (the
evaluation matrix and its report), :mod:`cnc_tools.params` (the parameter tool) and
:mod:`cnc_tools.benchmark` (loop rates and the ping-pong ceiling). They start and drive the graph
the way ``ros2 launch``, ``ros2 param``, ``ros2 bag`` and ``ros2 run`` would on a full ROS
installation.
"""
