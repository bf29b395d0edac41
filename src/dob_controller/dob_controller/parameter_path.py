# dob_controller/parameter_path.py - the controller node's parameter callbacks
"""The controller's one parameter path on rclpy's own parameter services.

:class:`ParameterPath` is mixed into :class:`dob_controller.controller_node.ControllerNode`:
rclpy calls its pre-set, set and post-set callbacks for every request. The pre-set callback
decides the request with :func:`dob_controller.changes.apply` (ROS-free), the set callback gives
rclpy that decision, and the post-set callback hands the accepted update to the cycle by one
reference swap (``self._pending``); the cycle takes it at its start (:meth:`_apply_update`).
"""

import time

from dob_common.params import plain
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.parameter import Parameter

from dob_controller import changes

__all__ = ['ParameterPath']


class ParameterPath:
    """Parameter callbacks of the controller node (a mixin of ``rclpy.node.Node``)."""

    def _read(self, name):
        try:
            return plain(self.get_parameter(name).value)
        except ParameterUninitializedException:
            return None

    def _values_now(self):
        """Return ``{name: value}`` of every schema parameter as declared (start-up)."""
        out = {'joints': self.joints, 'profiles': self.profiles}
        for spec in self.specs:
            out[spec.name] = self._read(spec.name)
        return out

    def on_pre_set(self, parameters):
        """Decide a request (:func:`dob_controller.changes.apply`); return what rclpy sets.

        Accepted: the completed request (a profile switch with its filters, an unchanged fixed
        value as it is). Refused: the request as it came (rclpy's type and range checks
        answer first, then :meth:`on_set` with the reasons), or, for a bad name or size, a
        stand-in that rclpy takes as declared, so that :meth:`on_set` gives the reason - also
        for a name rclpy would not name (an undeclared one) or would accept (an empty one).
        Never raises.
        """
        try:
            request = {p.name: plain(p.value) for p in parameters}
            running = (self._pending.filters if self._pending is not None
                       else self.law.dob.filters)
            outcome = changes.apply(self._values, request, changes.Context(
                self._known, self._fixed, self.dt, running, self._asked))
        except Exception as err:  # noqa: B902 - a pre-set callback must never raise
            outcome = changes.Refused([f'request could not be checked: {err!r}'])
        if isinstance(outcome, changes.Refused):
            if changes.request_reasons(request, self._known):
                out = [Parameter('active_profile', value=self._values['active_profile'])]
            else:
                out = list(parameters)      # rclpy's type and range checks come first
        else:
            given = {p.name: p for p in parameters}
            out = [given[k] if k in given and plain(given[k].value) == v
                   else Parameter(k, value=v) for k, v in outcome.changes.items()]
        self._outcome = (out, outcome)
        return out

    def _held(self, parameters):
        """Return the outcome :meth:`on_pre_set` decided for ``parameters`` (else None)."""
        held = self._outcome
        if held is None or len(held[0]) != len(parameters) or \
                not all(a is b for a, b in zip(held[0], parameters)):
            return None
        return held[1]

    def on_set(self, parameters):
        """Give rclpy the decision of :meth:`on_pre_set`: success or every reason."""
        outcome = self._held(parameters)
        if outcome is None:
            return SetParametersResult(successful=False, reason='request not checked')
        if isinstance(outcome, changes.Refused):
            self._outcome = None
            reason = '; '.join(outcome.reasons)
            self.get_logger().warning(f'parameter change refused: {reason}',
                                      throttle_duration_sec=1.0)
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True, reason=outcome.note)

    def on_post_set(self, parameters):
        """Hand the accepted update to the cycle: one reference swap."""
        outcome = self._held(parameters)
        self._outcome = None
        if outcome is None:
            self.get_logger().error('accepted parameters without a decision: not applied')
            return
        values = self._values = outcome.values
        self._asked = outcome.asked
        self.state_timeout = float(values['state_timeout'])
        self.state_timeout_ns = int(self.state_timeout * 1e9)
        self.reference_timeout = float(values['reference_timeout'])
        upd = outcome.update
        before = self._pending.active if self._pending is not None else self.active_name
        if upd.active != before:
            self._log_profile(upd.active)
        if upd.staged and (self._pending is None or upd.staged != self._pending.staged):
            self.get_logger().warning(f'filters staged (incomplete, not live): {upd.staged}')
        self._pending = upd

    def _log_profile(self, active):
        """Say which profile is live: at most one line a second, with the changes unsaid.

        Logged here (parameter thread), not where the cycle takes the update, and throttled
        before rclpy is called: an rclpy log call costs 0.3-0.6 ms (it inspects the caller's
        frame), as much as the rest of a swap, and a tool swapping 100 times a second would
        otherwise write 100 lines a second.
        """
        now = time.monotonic()
        last, unsaid = self._profile_log
        if now - last < 1.0:
            self._profile_log[1] = unsaid + 1
            return
        more = f'; {unsaid} more change(s) since the last such line' if unsaid else ''
        self.get_logger().info(f'filters now: profile {active!r} (from the next cycle){more}')
        self._profile_log[:] = [now, 0]

    def _apply_update(self, upd):
        """Take a new :class:`dob_controller.changes.Update` at a cycle boundary."""
        law = self.law
        law.kp, law.kd, law.reference = upd.kp, upd.kd, upd.reference
        law.set_excitation(upd.excitation)
        bank = law.dob
        if (upd.filters != bank.filters or np.any(upd.j_n != bank.j_n)
                or np.any(upd.b_n != bank.b_n)):
            law.request_swap(upd.filters, upd.j_n, upd.b_n)
            self.diag.filter_swaps += 1
        if upd.dob_enabled != law.dob_enabled:
            law.set_dob_enabled(upd.dob_enabled)
        self.active_name = upd.active
        self.diag.staged_filters = upd.staged
        self._applied = upd
