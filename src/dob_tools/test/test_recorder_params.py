"""The recorder's parameter table: README, refusals in the words users see (no rclpy)."""

import os

from dob_common.params import check_rows, defaults, markdown, readme_table
import pytest

from dob_tools.bag.recorder import SCHEMA

PKG = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_readme_table_is_the_generated_one():
    with open(os.path.join(PKG, 'README.md'), encoding='utf-8') as f:
        readme = f.read()
    assert readme_table(readme, 'recorder_node') == markdown(SCHEMA), \
        ('README table differs from dob_tools.bag.recorder.SCHEMA: run '
         'scripts/update_param_tables.py')


def test_defaults_are_valid_and_every_row_is_read_only():
    assert check_rows(SCHEMA, defaults(SCHEMA)) == []
    assert all(s.read_only and s.description for s in SCHEMA)


@pytest.mark.parametrize('name, value, words', [
    ('depth', 0, 'depth must be an integer >= 1, got 0'),
    ('max_queue', -3, 'max_queue must be an integer >= 1'),
    ('flush_period', -1.0, 'flush_period must be a number > 0, got -1.0'),
    ('discovery_period', 0.0, 'discovery_period must be a number > 0'),
    ('progress_period', float('nan'), 'progress_period must be finite'),
    ('compression', 'gzip', 'compression must be zstd, lz4 or none'),
    ('topics', 'abc', 'topics must be a list'),
])
def test_bad_values_are_refused_with_the_reason(name, value, words):
    values = dict(defaults(SCHEMA), **{name: value})
    reasons = check_rows(SCHEMA, values)
    assert len(reasons) == 1 and words in reasons[0], reasons


def test_smallest_positive_period_is_accepted():
    assert check_rows(SCHEMA, dict(defaults(SCHEMA), flush_period=1e-9)) == []


@pytest.mark.ros
def test_executables_import_no_rclpy_before_their_handlers():
    import subprocess
    import sys
    code = ('import sys, dob_tools.bag.recorder, dob_tools.set_profile, dob_tools.entry_points; '
            'assert "rclpy" not in sys.modules')
    subprocess.run([sys.executable, '-c', code], check=True, cwd=PKG)
