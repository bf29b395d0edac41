"""The simulator's real-time path imports only numpy and the standard library.

Checked in a fresh interpreter: whatever this pytest process has imported does not count.
"""

import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros    # starts processes (CLIs, fresh interpreters)

PKG_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OFFLINE = ('control', 'scipy', 'matplotlib')
STEPPING = ('dob_common.plant.arms', 'dob_common.plant.model', 'dob_common.plant.integrators',
            'flexible_arm_sim.sensing', 'flexible_arm_sim.commands',
            'dob_common.signals.disturbance', 'flexible_arm_sim.params')


def loaded_after_import(modules, work=''):
    """Top-level packages in ``sys.modules`` after importing ``modules`` (and running ``work``)."""
    code = (f'import importlib, json, sys\n'
            f'for m in {list(modules)!r}:\n'
            f'    importlib.import_module(m)\n'
            f'{work}\n'
            f'print(json.dumps(sorted({{k.split(".")[0] for k in sys.modules}})))\n')
    out = subprocess.run([sys.executable, '-c', code], check=True, cwd=PKG_DIR,
                         capture_output=True, text=True)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def test_stepping_modules_load_no_offline_library():
    # import and take a step, as the node does at start-up
    work = ('from flexible_arm_sim.params import load_arm_params\n'
            'from dob_common.plant.integrators import ArmStepper\n'
            'from dob_common.plant.model import equilibrium_for_posture\n'
            'arm = load_arm_params()\n'
            'tau, x = equilibrium_for_posture(arm, [0.0, 1.0])\n'
            'ArmStepper(arm).step(x, tau, 1e-3)\n')
    loaded = loaded_after_import(STEPPING, work)
    assert 'flexible_arm_sim' in loaded and 'numpy' in loaded
    bad = loaded & set(OFFLINE + ('rclpy',))
    assert not bad, sorted(bad)


@pytest.mark.slow
def test_the_check_sees_an_offline_import():
    # the same probe does report python-control when an offline helper pulls it in
    work = ('from flexible_arm_sim.params import load_arm_params\n'
            'from dob_common.plant.model import linearise\n'
            'linearise(load_arm_params(), [0.0, 1.0])\n')
    loaded = loaded_after_import(STEPPING, work)
    assert 'control' in loaded


def test_sim_node_loads_no_offline_library():
    pytest.importorskip('rclpy')
    loaded = loaded_after_import(['flexible_arm_sim.sim_node'])
    assert 'rclpy' in loaded
    bad = loaded & set(OFFLINE)
    assert not bad, sorted(bad)
