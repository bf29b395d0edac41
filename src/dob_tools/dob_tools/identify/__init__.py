"""Data-driven DOB design: record -> identify -> design -> certify, no rclpy.

Modules: :mod:`.plants` (plants of eq. (19) for the harness), :mod:`.harness` (the lockstep
closed loop in Python), :mod:`.bags` (runs to and from bags, read with
:meth:`dob_tools.bag.reader.Bag.columns`), :mod:`.runs` (what a run was - controller, excited
joint, period, posture, payload - from its sidecar; conditions), :mod:`.frf` (closed-loop-safe
FRF estimation), :mod:`.truth` (linearisation with the other joints' loops),
:mod:`.model_fit` (the fitted plant models), :mod:`.fit` (nominal model, Delta, W_U, E, W_Q,
spec), :mod:`.pipeline` (the chain, the data certificates), :mod:`.study` (what certifies, and
why not), :mod:`.deploy` (the identified nominal model as a parameter file), :mod:`.report` (the
report of ``scripts/run_data_driven_design.sh``).

One BLAS thread: the fits solve many small problems (SVDs of ~1000 x 20 Jacobians), for
which OpenBLAS's threads only contend - on the shared 2-core machine an SVD took 23 ms with
two threads against 0.45 ms with one. Unless the user set them, ``OPENBLAS_NUM_THREADS`` and
``OMP_NUM_THREADS`` are set to 1 when this package is imported before numpy.
"""

import os
import sys

if 'numpy' not in sys.modules:       # BLAS reads these once, when numpy loads it
    for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS'):
        os.environ.setdefault(_var, '1')
