"""A signal during start-up ends a node quietly, wherever it lands (dob_common.spinning).

:class:`~dob_common.spinning.Interrupted` is raised wherever the start-up is when SIGINT or
SIGTERM arrives. Two places turn it into something else, both seen in ``test/test_signals.py``
on a loaded machine: an import that converts it into an ``ImportError`` (numpy's
"PyCapsule_Import could not import module datetime"), and a callback of the import machinery
whose exceptions Python only reports ("Exception ignored in ..."). Each is reproduced here in a
child interpreter, exactly where the signal left it; the checks are the exit status and
that nothing like a traceback is printed - and that an unrelated error still is.
"""

import os
import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.ros    # starts processes (fresh interpreters)

PKG = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _run(body):
    script = textwrap.dedent("""
        import os, signal, sys
        sys.path.insert(0, {pkg!r})
        from dob_common import spinning
        spinning.install_signal_handlers()
    """).format(pkg=PKG) + textwrap.dedent(body)
    return subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=120)


def test_an_import_broken_by_the_signal_ends_the_start_up_with_status_0():
    out = _run("""
        def make_node():
            os.kill(os.getpid(), signal.SIGINT)        # Interrupted, raised right here ...
        def broken_import():
            try:
                make_node()
            except BaseException as err:               # ... comes back as an ImportError
                raise ImportError('PyCapsule_Import could not import module "datetime"') \\
                    from None
        sys.exit(spinning.run_node(broken_import, args=[]))
    """)
    assert (out.returncode, out.stderr) == (0, '')


def test_a_signal_in_a_callback_python_only_reports_is_silent():
    out = _run("""
        class Finalised:
            def __del__(self):
                os.kill(os.getpid(), signal.SIGINT)    # Interrupted in __del__: unraisable
        Finalised()
        assert spinning.stop_requested() == [signal.SIGINT]
        class Broken:
            def __del__(self):
                raise ValueError('a real error in a finaliser')
        Broken()
    """)
    assert out.returncode == 0, out.stderr
    assert 'Interrupted' not in out.stderr
    assert 'a real error in a finaliser' in out.stderr      # other reports are kept


def test_an_error_without_a_signal_is_not_hidden():
    out = _run("""
        def make_node():
            raise ImportError('a missing module')
        sys.exit(spinning.run_node(make_node, args=[]))
    """)
    assert out.returncode == 1 and 'a missing module' in out.stderr
