# dob_tools/analysis/__init__.py - analysis of the recorded DOB experiments (ROS-free).
"""Analyse the recorded experiments of Yun & Su (2014), Sec. IV.C, Figs. 9-11, plus a swap.

One module per job:

- :mod:`.sidecars` - load and check the JSON sidecars of ``run_experiments``, and what the
  run's simulator was started with;
- :mod:`.metrics` - steady-state amplitude, step deviation, swap jumps, envelope growth,
  sample gaps;
- :mod:`.predictions` - linear predictions from the arm and controller each run used;
- :mod:`.compare` - pair binomial / optimal runs and compare them with the paper;
- :mod:`.runs` - :func:`analyse`: all of the above over an output directory, and
  :func:`load_controller_state`: ``/dob_controller/controller_state`` of a bag as arrays;
- :mod:`.figures` - the PNG plots; :mod:`.report` - ``report.md`` and ``results.json``.

The paper's numbers come from :mod:`dob_common.paper`. The console script is
``analyse_experiments`` (:mod:`dob_tools.analysis.cli`).
"""

from dob_tools.analysis.compare import PAPER, TOLERANCE
from dob_tools.analysis.metrics import (steady_state_amplitude, step_max_deviation,
                                        swap_analysis)
from dob_tools.analysis.predictions import (controller_settings, linear_step_bound,
                                            run_arm, run_prediction)
from dob_tools.analysis.report import format_table, write_report
from dob_tools.analysis.runs import analyse, CONTROLLER_STATE_TOPIC, load_controller_state
from dob_tools.analysis.sidecars import AnalysisError, load_sidecars, simulator_parameters

__all__ = [
    'AnalysisError', 'CONTROLLER_STATE_TOPIC', 'PAPER', 'TOLERANCE', 'analyse',
    'controller_settings', 'format_table', 'linear_step_bound',
    'load_controller_state', 'load_sidecars', 'run_arm', 'run_prediction',
    'simulator_parameters', 'steady_state_amplitude', 'step_max_deviation', 'swap_analysis',
    'write_report',
]
