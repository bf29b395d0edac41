"""The fast tier stays fast and process-free: a test file that starts processes is marked ``ros``.

A test counts as starting processes when it uses the harness's process or rclpy pieces
(``NodeProcess``, ``installed_executable``, the ``rclpy_context`` / ``rig`` fixtures, the sim
probe, the experiment runner's environment), ``subprocess``, the hostile-input suite's
``run_cli``, or a function of its own file that uses ``subprocess``; it must then carry
``pytest.mark.ros``, on the module (``pytestmark``) or on the test.
"""

import ast
import glob
import os

from ros_harness import WORKSPACE

_PROCESS = ('NodeProcess', 'installed_executable', 'start_sim', 'start_recorder', 'ros_env',
            'subprocess', 'run_cli')
_FIXTURES = ('rclpy_context', 'rig', 'probe', 'loop_factory')


def _marks(decorators):
    return {ast.unparse(d) for d in decorators}


def _unmarked(path):
    tree = ast.parse(open(path, encoding='utf-8').read())
    module_ros = any(isinstance(n, ast.Assign) and any(
        getattr(t, 'id', '') == 'pytestmark' for t in n.targets) and 'mark.ros' in
        ast.unparse(n.value) for n in tree.body)
    if module_ros:
        return []
    spawn = set(_PROCESS)
    for node in tree.body:      # the file's own helpers that start processes
        if isinstance(node, ast.FunctionDef) and not node.name.startswith('test') and any(
                isinstance(n, ast.Name) and n.id in _PROCESS for n in ast.walk(node)):
            spawn.add(node.name)
    bad = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.FunctionDef) or not node.name.startswith('test'):
            continue
        names = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}
        args = {a.arg for a in node.args.args}
        if (names & spawn or args & set(_FIXTURES)) and not any(
                'mark.ros' in m for m in _marks(node.decorator_list)):
            bad.append(f'{os.path.relpath(path, WORKSPACE)}::{node.name}')
    return bad


def test_every_test_that_starts_processes_is_marked_ros():
    files = glob.glob(os.path.join(WORKSPACE, 'test', 'test_*.py')) + glob.glob(
        os.path.join(WORKSPACE, 'src', '*', 'test', '**', 'test_*.py'), recursive=True)
    bad = [t for f in sorted(files) for t in _unmarked(f)]
    assert bad == [], 'tests that start processes without the ros marker:\n' + '\n'.join(bad)


def test_the_check_sees_an_unmarked_test(tmp_path):
    f = tmp_path / 'test_x.py'
    f.write_text('def test_a(rclpy_context):\n    pass\n\n\n'
                 'import pytest\n\n\n@pytest.mark.ros\ndef test_b(rig):\n    pass\n\n\n'
                 'def _spawn():\n    subprocess.run([])\n\n\n'
                 'def test_c():\n    _spawn()\n')
    assert [t.split('::')[1] for t in _unmarked(str(f))] == ['test_a', 'test_c']
