"""Data-driven DOB design (issue 14): record -> identify -> design -> certify, no rclpy.

Modules: :mod:`.plants` (plants of eq. (19) for the harness), :mod:`.harness` (the lockstep
closed loop in Python), :mod:`.frf` (closed-loop-safe FRF estimation), :mod:`.truth`
(linearisation with the other joints' loops), :mod:`.fit` (nominal model, Delta, W_U, E,
W_Q, spec), :mod:`.certify_data` (robust stability on the measured perturbations).
"""
