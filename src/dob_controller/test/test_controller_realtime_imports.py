"""The 1 kHz path of the controller imports only numpy and the standard library.

Each module is imported in a fresh interpreter (nothing else loaded before it) and the test
looks at ``sys.modules`` afterwards: python-control, scipy and matplotlib are offline tools and
must not be pulled in by the control law, the observer bank, the Q-filter helpers, the
reference and excitation generators or the parameter table. scipy is imported lazily by
:func:`dob_common.qfilter.discretise` when a filter is (re)discretised at parameter time.
"""

import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros    # starts processes (CLIs, fresh interpreters)

PKG = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REALTIME = ['dob_common.dob', 'dob_common.control_law', 'dob_common.qfilter',
            'dob_controller.params', 'dob_common.signals.reference',
            'dob_common.signals.excitation']
OFFLINE = ('control', 'scipy', 'matplotlib', 'rclpy')


def _loaded_after_import(module):
    code = (f'import sys, json; sys.path.insert(0, {PKG!r}); import {module}; '
            f'print(json.dumps(sorted(m for m in {OFFLINE!r} if m in sys.modules)))')
    out = subprocess.run([sys.executable, '-c', code], check=True, capture_output=True,
                         text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.parametrize('module', REALTIME)
def test_realtime_module_imports_no_offline_library(module):
    assert _loaded_after_import(module) == []


@pytest.mark.slow
def test_the_check_sees_an_offline_import():
    # the same probe reports an offline library that a module pulls in
    assert _loaded_after_import('scipy.signal') == ['scipy']


def test_discretisation_still_works_with_the_lazy_scipy_import():
    code = (f'import sys; sys.path.insert(0, {PKG!r}); '
            'from dob_common.qfilter import discretise; '
            'Ad, Bd, Cd, Dd = discretise([3.0, 3.0, 1.0], [1.0, 3.0, 3.0, 1.0], 1e-3, 1.0, 0.0); '
            "assert Ad.shape == (3, 3); assert 'scipy' in sys.modules")
    subprocess.run([sys.executable, '-c', code], check=True)
