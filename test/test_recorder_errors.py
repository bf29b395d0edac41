"""Recorder errors: one clear line and a non-zero status; a full disk leaves a recoverable bag.

Bad parameters and unusable outputs end the recorder with status 2 and one line naming the
reason. A disk that fills up while recording (a real, tiny tmpfs where this runs as root and may
mount one; otherwise skipped - src/dob_tools/test/test_bag_recover.py injects the same error
in-process) ends it with status 1 and one line; ``dob_bag recover`` on that full disk fails without touching a
byte; a copy on a roomy disk recovers into a gap-free prefix of what was published.
"""

import hashlib
import os
import shutil
import signal
import subprocess
import uuid

import pytest

from helpers.recorder_test_tools import frames, numbered, start_recorder
from ros_harness import installed_executable, ros_env

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def error_lines(log):
    return [ln for ln in log.splitlines() if ln.startswith('recorder_node:')]


@pytest.mark.parametrize('setup, params, reason', [
    ('file', [], 'Not a directory'),
    ('bag', [], 'refusing to overwrite a bag'),
    (None, ['depth:=0'], 'parameter depth must be an integer >= 1'),
    (None, ['flush_period:=-1.0'], 'parameter flush_period must be a number > 0'),
    (None, ['compression:=gzip'], 'parameter compression must be zstd, lz4 or none'),
    (None, ['depth:=abc'], 'depth'),
])
def test_bad_start_is_one_line_and_status_2(tmp_path, setup, params, reason):
    output = tmp_path / 'bag'
    if setup == 'file':
        (tmp_path / 'plain').write_text('x')
        output = tmp_path / 'plain' / 'bag'
    elif setup == 'bag':
        output.mkdir()
        (output / 'metadata.yaml').write_text('x')
    rec = start_recorder(output, *params, wait=False)
    assert rec.proc.wait(30) == 2, rec.log()
    log = rec.log()
    assert 'Traceback' not in log, log
    lines = error_lines(log)
    assert len(lines) == 1 and reason in lines[0], log


def digest(path):
    out = {}
    for root, _, files in os.walk(path):
        for name in files:
            with open(os.path.join(root, name), 'rb') as f:
                out[name] = hashlib.sha256(f.read()).hexdigest()
    return out


@pytest.fixture
def tiny_disk(tmp_path):
    """Mount a 512 KiB tmpfs (root only; removed after the test), else skip."""
    mnt = tmp_path / f'tiny-{uuid.uuid4().hex[:8]}'
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(
            ['mount', '-t', 'tmpfs', '-o', 'size=512k', 'tmpfs', str(mnt)],
            capture_output=True).returncode != 0:
        pytest.skip('cannot mount a tiny tmpfs here (not root?); injected errors only')
    try:
        yield mnt
    finally:
        subprocess.run(['umount', str(mnt)], check=False)


def test_disk_full_while_recording_then_recover_never_destroys(tmp_path, tiny_disk):
    bag = tiny_disk / 'full'
    rec = start_recorder(bag, 'topics:=[/numbered]', 'compression:=none',
                         'flush_period:=0.2')
    pub = numbered('/numbered', 1000, 60000)
    assert rec.proc.wait(120) == 1, rec.log()
    log = rec.log()
    assert 'Traceback' not in log, log
    lines = error_lines(log)
    assert len(lines) == 1 and 'No space left on device' in lines[0], log
    pub.stop(signal.SIGINT)
    dob_bag = installed_executable('dob_tools', 'dob_bag')
    # recover on the full disk itself: fails with one line, not one byte changed
    before = digest(bag)
    out = subprocess.run([dob_bag, 'recover', str(bag)], capture_output=True, text=True,
                         env=ros_env())
    assert out.returncode == 1, out
    assert len(out.stderr.strip().splitlines()) == 1 and 'original left unchanged' in out.stderr
    assert digest(bag) == before
    # twice: same answer, still nothing changed
    again = subprocess.run([dob_bag, 'recover', str(bag)], capture_output=True, text=True,
                           env=ros_env())
    assert again.returncode == 1 and digest(bag) == before
    # a copy of that bag on a roomy disk recovers: a gap-free prefix of what was published
    copy = tmp_path / 'copy' / 'full'
    shutil.copytree(bag, copy)
    out = subprocess.run([dob_bag, 'recover', str(copy)], capture_output=True, text=True,
                         env=ros_env())
    assert out.returncode == 0, out
    got = frames(copy, '/numbered')
    assert len(got) > 100 and got == [str(i) for i in range(len(got))]
    assert f'kept {len(got)} messages from' in out.stdout
    out = subprocess.run([dob_bag, 'recover', str(copy)], capture_output=True, text=True,
                         env=ros_env())
    assert out.returncode == 0 and 'already complete' in out.stdout
