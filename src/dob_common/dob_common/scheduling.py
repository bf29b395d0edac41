# dob_common/scheduling.py - real-time scheduling of a node's threads (Linux)
"""Put a process's threads on ``SCHED_FIFO`` (Linux).

A node's callbacks run in the thread that spins its executor, but its messages are delivered
by the middleware's threads (Fast DDS receive and event threads), created when the node is.
On a loaded machine every one of them waits its turn behind ordinary processes. With
``SCHED_FIFO`` they run as soon as they are runnable, as ros2_control's ``thread_priority``
does for its update loop. :func:`make_realtime` sets every thread that exists now (threads
created later by one of them inherit its policy). Needs an rtprio limit (``ulimit -r``,
``/etc/security/limits.conf``) or ``CAP_SYS_NICE``. No rclpy here.
"""

import os

__all__ = ['make_realtime', 'thread_policies']


def _tids(pid='self'):
    return sorted(int(t) for t in os.listdir(f'/proc/{pid}/task'))


def make_realtime(priority, pid='self'):
    """Set ``SCHED_FIFO`` at ``priority`` on every thread of a process.

    Parameters
    ----------
    priority : int
        1 (lowest) .. 99 (highest).
    pid : int or 'self'
        The process (default this one); threads it creates later inherit their creator's.

    Returns
    -------
    (int, str or None)
        The number of threads set, and None, or 0 and why the system refused (every thread
        is then back on the policy it had).
    """
    if not 1 <= int(priority) <= 99:
        raise ValueError(f'realtime priority must be 1..99, got {priority!r}')
    if not hasattr(os, 'sched_setscheduler'):
        return 0, 'SCHED_FIFO is not available on this system (Linux only)'
    done = []
    prio = int(priority)
    for tid in _tids(pid):
        try:
            before = (os.sched_getscheduler(tid), os.sched_getparam(tid))
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(prio))
        except ProcessLookupError:
            continue                # the thread ended meanwhile: nothing to schedule
        except OSError as err:
            for t, (policy, param) in done:
                try:
                    os.sched_setscheduler(t, policy, param)
                except ProcessLookupError:
                    continue
            return 0, (f'{err.strerror or err} (needs an rtprio limit of at least {priority}: '
                       'ulimit -r, /etc/security/limits.conf; or CAP_SYS_NICE)')
        done.append((tid, before))
    return len(done), None


def thread_policies(pid):
    """Return ``{tid: (policy, priority)}`` of the threads of process ``pid``.

    >>> own = thread_policies(os.getpid())
    >>> os.getpid() in own and all(p >= 0 for p, _ in own.values())
    True
    """
    out = {}
    for t in os.listdir(f'/proc/{pid}/task'):
        tid = int(t)
        try:
            out[tid] = (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
        except ProcessLookupError:
            continue                # the thread ended while listing
    return out
