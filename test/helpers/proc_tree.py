"""The process tree of a running node, read from ``/proc`` (Linux): children, ended or not."""

import os

MODULE = 'dob_controller.param_process'


def parameter_process(pid):
    """Return the pids of ``pid``'s children that run the parameter process."""
    out = []
    for task in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{task}/children') as f:
                kids = [int(k) for k in f.read().split()]
        except OSError:
            continue
        for kid in kids:
            try:
                with open(f'/proc/{kid}/cmdline', 'rb') as f:
                    argv = f.read().split(b'\0')
            except OSError:
                continue
            if MODULE.encode() in argv:
                out.append(kid)
    return out


def gone(pid):
    """Return True when ``pid`` has ended (no such process, or a zombie nobody reaped)."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] in ('Z', 'X')
    except OSError:
        return True
