# dob_tools/experiments - experiments as data: an experiment file and the runner that executes it.
"""Experiments as data (ROS-free schema, a runner that starts the processes).

:mod:`dob_tools.experiments.schema` reads and validates an experiment file (format
``dob_experiments/1``, e.g. ``config/experiments/paper.yaml``), :mod:`.sweep` expands its
sweep entries into grids of runs;
:mod:`dob_tools.experiments.plan` turns one run into the command lines of its processes;
:mod:`dob_tools.experiments.cli` (console script ``run_experiments``) schedules the runs, side
by side with ``--jobs N``, each in its own ROS domain; :mod:`dob_tools.experiments.runner` runs
one (its nodes supervised through :mod:`dob_tools.experiments.supervision`), a lockstep run's
nodes in one process (``compose``, :mod:`dob_common.compose`) unless ``composition: separate``.
"""
