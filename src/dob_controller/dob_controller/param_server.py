# dob_controller/param_server.py - the node's parameter services, served off the control thread
"""The six parameter services of a node, answered by a thread of their own.

The controller's parameter process (:mod:`dob_controller.param_process`) serves them with this
class in the controller's name; with the parameter ``parameter_services:=thread`` the
controller serves them from a thread of its own process.

rclpy's :class:`rclpy.parameter_service.ParameterService` answers the parameter services in the
node's executor, i.e. in the thread that also answers the joint states: every request (and
its validation: discretisation, eigenvalues) then delays a control cycle. This module serves
the same services, with the same names and the same semantics as rclpy 7 (Jazzy)
``parameter_service.py``, from a hidden helper node spun by its own executor in a daemon
thread:

- ``set_parameters`` applies the parameters one at a time, each through
  ``node.set_parameters_atomically([param])`` (pre-set, on-set, post-set callbacks), exactly as
  rclpy does (this is what ``ros2 param load`` and ``ros2 param set`` use);
- ``set_parameters_atomically`` hands the whole list to ``node.set_parameters_atomically``;
- get/list/describe/get_types answer as rclpy does.

Two differences, both on error paths: a request naming an undeclared parameter is refused
with the parameter's name (rclpy 7.1 loses it: its generator is consumed before the message
is built), and an exception of a callback becomes a refusal with the reason instead of
ending the process. The node is told when a request begins and ends (``begin_request``,
``end_request``), so that it can make the outcome of a whole request live at once.
"""

import threading

from rcl_interfaces.msg import ListParametersResult, SetParametersResult
from rcl_interfaces.srv import DescribeParameters, GetParameters, GetParameterTypes
from rcl_interfaces.srv import ListParameters, SetParameters, SetParametersAtomically
from rclpy.exceptions import ParameterNotDeclaredException, ParameterUninitializedException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_parameters

__all__ = ['ParameterServer']


class ParameterServer:
    """Serve ``node``'s parameter services from a helper thread.

    Parameters
    ----------
    node : rclpy.node.Node
        Created with ``start_parameter_services=False``. It may define ``begin_request()``
        and ``end_request()``, called around every set request.
    base : str, optional
        Fully qualified name the services are named after (default ``node``'s).
    host : rclpy.node.Node, optional
        Node that offers the services and is spun by the thread (default: a hidden helper
        node; ``node`` itself where nothing else spins it, as in the parameter process).
    """

    def __init__(self, node, base=None, host=None):
        self._node = node
        base = base or node.get_fully_qualified_name()
        self._own_helper = host is None
        self._helper = host or Node(f'_{node.get_name()}_parameter_services',
                                    namespace=node.get_namespace(), context=node.context,
                                    use_global_arguments=False,
                                    start_parameter_services=False, enable_rosout=False)
        for srv, name, cb in (
                (DescribeParameters, 'describe_parameters', self._describe),
                (GetParameters, 'get_parameters', self._get),
                (GetParameterTypes, 'get_parameter_types', self._get_types),
                (ListParameters, 'list_parameters', self._list),
                (SetParameters, 'set_parameters', self._set),
                (SetParametersAtomically, 'set_parameters_atomically', self._set_atomically)):
            self._helper.create_service(srv, f'{base}/{name}', cb,
                                        qos_profile=qos_profile_parameters)
        self._executor = SingleThreadedExecutor(context=node.context)
        self._executor.add_node(self._helper)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name='parameter_services',
                                        daemon=True)
        self._thread.start()

    @property
    def thread_id(self):
        """Native id of the thread that answers the services."""
        return self._thread.native_id

    def _spin(self):
        while not self._stop.is_set() and self._node.context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.1)
            except Exception as err:  # noqa: B902 - a shutdown race must not kill the thread
                if self._stop.is_set() or not self._node.context.ok():
                    return
                self._node.get_logger().error(f'parameter service: {err!r}')

    def shutdown(self):
        """Stop the thread and destroy the helper node."""
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        self._executor.shutdown(timeout_sec=1.0)
        if self._own_helper:
            self._helper.destroy_node()

    # ---- rclpy 7 parameter_service.py semantics ----------------------------------------------
    def _describe(self, request, response):
        node = self._node
        for name in request.names:
            try:
                response.descriptors.append(node.describe_parameter(name))
            except ParameterNotDeclaredException:
                response.descriptors = node.describe_parameters([])
                return response
        return response

    def _get(self, request, response):
        node = self._node
        for name in request.names:
            try:
                param = node.get_parameter(name)
            except (ParameterNotDeclaredException, ParameterUninitializedException):
                response.values = node.get_parameters([])
                return response
            response.values.append(param.get_parameter_value())
        return response

    def _get_types(self, request, response):
        node = self._node
        for name in request.names:
            try:
                response.types.append(node.get_parameter_type(name))
            except ParameterNotDeclaredException:
                response.types = node.get_parameter_types([])
                return response
        return response

    def _list(self, request, response):
        try:
            response.result = self._node.list_parameters(request.prefixes, request.depth)
        except (TypeError, ValueError):
            response.result = ListParametersResult()
        return response

    def _apply(self, params):
        """``node.set_parameters_atomically(params)``; every failure becomes a refusal."""
        node = self._node
        undeclared = [p.name for p in params if not node.has_parameter(p.name)]
        try:
            return node.set_parameters_atomically(params)
        except ParameterNotDeclaredException:
            return SetParametersResult(
                successful=False, reason=f'undeclared parameter(s): {", ".join(undeclared)}')
        except Exception as err:  # noqa: B902 - no request may end the node
            node.get_logger().error(f'parameter request failed: {err!r}')
            return SetParametersResult(successful=False, reason=f'internal error: {err!r}')

    def _set(self, request, response):
        self._begin()
        try:
            for p in request.parameters:
                try:
                    param = Parameter.from_parameter_msg(p)
                except Exception as err:  # noqa: B902 - a malformed message is refused
                    response.results.append(SetParametersResult(
                        successful=False, reason=f'malformed parameter {p.name!r}: {err}'))
                    continue
                response.results.append(self._apply([param]))
        finally:
            self._end()
        return response

    def _set_atomically(self, request, response):
        self._begin()
        try:
            try:
                params = [Parameter.from_parameter_msg(p) for p in request.parameters]
            except Exception as err:  # noqa: B902
                response.result = SetParametersResult(successful=False,
                                                      reason=f'malformed parameter: {err}')
                return response
            response.result = self._apply(params)
        finally:
            self._end()
        return response

    def _begin(self):
        hook = getattr(self._node, 'begin_request', None)
        if hook is not None:
            hook()

    def _end(self):
        hook = getattr(self._node, 'end_request', None)
        if hook is not None:
            try:
                hook()
            except Exception as err:  # noqa: B902
                self._node.get_logger().error(f'parameter request end failed: {err!r}')
