# dob_tools/experiments/cli.py - console script `run_experiments`: execute experiment files.
"""Run the experiments of one or more experiment files as ROS processes, recorded as MCAP bags.

Usage::

    run_experiments FILE [FILE ...] --out DIR [--set NAME=VALUE] [--jobs N] [--only NAME]
                    [--rate HZ] [--timing lockstep|realtime] [--composition composed|separate]
                    [--domain-base ID] [--list] [--overwrite]

Every run is executed by a worker process of its own, in a ROS domain of its own
(``--domain-base`` + index), with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` bound to loopback
(:func:`dob_common.dds.loopback_env`); ``--jobs N``
runs N of them side by side (default: the number of cores). A worker starts the recorder, the
controller and the simulator: composed (default for lockstep runs) in one process and one
executor (``ros2 run dob_tools compose``), separate (default for real-time runs) each as a
process of its own; every node process is a process group of its own and ends when the worker
dies, even by SIGKILL. The worker waits for readiness on the ROS graph (never on log wording):

1. the recorder's node is in the graph;
2. the controller's parameter services answer; its live parameters are dumped (GetParameters)
   into the sidecar, so that the report shows what was actually loaded;
3. the simulator starts with ``start_on_trigger:=true``: it publishes nothing and does not
   step;
4. the worker waits until the recorder has matched every publisher of every topic the
   controller and the simulator publish (the graph's publishers against the recorder's
   ``~/status``), then calls the simulator's ``~/start``: the loop's first state is offered
   only now, so the first recorded message of each loop topic carries the run's first stamp;
5. a ``swap`` of a lockstep run is sent before the start with ``set_profile --switch-at`` (the
   controller's ``switch_at``: live at the first state stamped at or after ``at``), of a real-time
   run with ``set_profile --at-time``; its exit status is checked (a refused swap fails the run
   with the controller's reason).

Every exit status is checked: a dead or failing node, a refused swap or a missed readiness
deadline fails the run with its reason. Each run writes ``DIR/<name>/`` (the bag),
``DIR/<name>.json`` (the sidecar, JSON: the run's entry, the processes and their arguments and
exit statuses, the live parameters at start and end, the first stamp and count of every
recorded topic) and ``DIR/logs/<name>/*.log``; ``DIR/experiments.json`` lists all runs.
An ``--out`` that already holds results (``experiments.json``, a run's bag or sidecar) is
refused unless ``--overwrite`` is given; the sidecars and the index are written all or nothing
(temporary file, fsync, rename), so a full or read-only disk ends with one line and leaves no
file that claims success.
"""

import concurrent.futures
import json
import os
import signal
import subprocess
import sys
import threading
import time

from dob_common.dds import loopback_env
from dob_common.files import check_regular, InputFileError, MAX_YAML_BYTES, write_atomic
from dob_common.spinning import ArgumentParser

from dob_tools.experiments.runner import ATTEMPTS, run_one
from dob_tools.experiments.schema import ExperimentFileError, load_experiment_files
from dob_tools.experiments.supervision import ends_with_parent

__all__ = ['main']


def _worker_main(plan_path):
    with open(plan_path, encoding='utf-8') as f:
        plan = json.load(f)
    try:
        car = run_one(plan['run'], plan['out'], plan['domain'], plan.get('attempts', ATTEMPTS))
    except KeyboardInterrupt:
        print(f'{plan["run"]["name"]}: interrupted', file=sys.stderr)
        return 130
    if car['status'] != 'ok':
        print(f'{car["name"]}: {car["reason"]}', file=sys.stderr)
        return 1
    return 0


def _domain(base, index):
    return (base - 1 + index) % 232 + 1


class _Scheduler:
    """Run workers side by side; forward SIGINT/SIGTERM to them by PID."""

    def __init__(self, runs, out, jobs, domain_base, attempts=ATTEMPTS):
        self.runs, self.out, self.jobs, self.base = runs, out, jobs, domain_base
        self.attempts = attempts
        self.lock = threading.Lock()
        self.live = {}
        self.stopping = False
        self.done = 0

    def _one(self, index, run):
        domain = _domain(self.base, index)
        plan = os.path.join(self.out, 'logs', run['name'], 'plan.json')
        os.makedirs(os.path.dirname(plan), exist_ok=True)
        with open(plan, 'w', encoding='utf-8') as f:
            json.dump({'run': run, 'out': self.out, 'domain': domain,
                       'attempts': self.attempts}, f, indent=1)
        env = loopback_env(dict(os.environ, ROS_DOMAIN_ID=str(domain),
                                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1'))
        env.pop('ROS_LOCALHOST_ONLY', None)
        env.pop('ROS_STATIC_PEERS', None)
        t0 = time.monotonic()
        with self.lock:
            if self.stopping:
                return {'name': run['name'], 'status': 'failed', 'reason': 'interrupted'}
            print(f'   start {run["name"]} (domain {domain})', flush=True)
            proc = subprocess.Popen(
                [sys.executable, '-m', 'dob_tools.experiments.cli', '--worker', plan],
                env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                start_new_session=True, preexec_fn=ends_with_parent())
            self.live[proc.pid] = proc
        output = proc.communicate()[0]
        with self.lock:
            del self.live[proc.pid]
            self.done += 1
            done = self.done
        car_path = os.path.join(self.out, f'{run["name"]}.json')
        try:
            with open(car_path, encoding='utf-8') as f:
                car = json.load(f)
        except (OSError, ValueError):
            car = {'status': 'failed', 'reason': f'worker exit {proc.returncode}, no sidecar: '
                                                 + (output.strip().splitlines() or [''])[-1]}
        wall = time.monotonic() - t0
        status = 'ok' if car.get('status') == 'ok' and proc.returncode == 0 else 'failed'
        note = ''
        if status == 'ok' and not car.get('loop_start', {}).get('complete', False):
            note = f' (first stamps late: {car.get("loop_start", {}).get("late")})'
        print(f'   [{done}/{len(self.runs)}] {run["name"]}: '
              f'{status if status == "ok" else "FAILED: " + str(car.get("reason"))} '
              f'({wall:.0f} s wall, {car.get("composition", "?")}'
              + (f', start-up {car["startup_s"]:.1f} s' if car.get('startup_s') else '')
              + f'){note}', flush=True)
        return {'name': run['name'], 'status': status, 'reason': car.get('reason'),
                'domain': domain, 'wall_s': wall, 'sidecar': car_path}

    def interrupt(self, signum, _frame):
        with self.lock:
            self.stopping = True
            for pid in list(self.live):
                try:
                    os.kill(pid, signal.SIGINT)
                except ProcessLookupError:
                    pass

    def run(self):
        with concurrent.futures.ThreadPoolExecutor(max_workers=self.jobs) as pool:
            futures = [pool.submit(self._one, i, r) for i, r in enumerate(self.runs)]
            return [f.result() for f in futures]


def _unreadable(paths):
    """Return ``'<path>: reason'`` of the first path that is not a readable regular file."""
    for path in paths:
        try:
            check_regular(path, MAX_YAML_BYTES)
        except InputFileError as err:
            return str(err)
    return None


def _check_out(out, runs, overwrite):
    """Return why ``out`` cannot take these runs' results (None: it can; it then exists)."""
    if os.path.lexists(out) and not os.path.isdir(out):
        return f'{out}: exists and is not a directory'
    held = [n for n in ('experiments.json',) if os.path.lexists(os.path.join(out, n))]
    for r in runs:
        held += [n for n in (r['name'], f'{r["name"]}.json')
                 if os.path.lexists(os.path.join(out, n))]
    if held and not overwrite:
        more = f' and {len(held) - 4} more' if len(held) > 4 else ''
        return (f'{out}: holds results ({", ".join(held[:4])}{more}); give --overwrite to '
                'replace them, or another --out')
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as err:
        return f'{out}: cannot create ({err.strerror or err})'
    if not os.access(out, os.W_OK | os.X_OK):
        return f'{out}: not writable'
    return None


def main(argv=None):
    """Entry point of ``run_experiments``; returns the exit status.

    0: every run ok; 1: a run failed (its reason is printed); 2: bad arguments or a malformed
    experiment file (one line per problem); 130: interrupted.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ['--worker'] and len(argv) == 2:
        return _worker_main(argv[1])
    parser = ArgumentParser(prog='run_experiments',
                            description=__doc__.splitlines()[0])
    parser.add_argument('files', nargs='+', help='experiment files (dob_experiments/1)')
    parser.add_argument('--out', help='output directory (bags, sidecars, logs)')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='value of ${NAME} in the files (e.g. design_dir=results/design)')
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                        help='runs side by side, each in its own ROS domain (default: cores)')
    parser.add_argument('--only', action='append', default=[], metavar='NAME',
                        help='run only these runs (repeatable)')
    parser.add_argument('--rate', type=float, default=None, help='rate_hz of every run')
    parser.add_argument('--timing', choices=('lockstep', 'realtime'), default=None,
                        help='timing of every run')
    parser.add_argument('--composition', choices=('composed', 'separate'), default=None,
                        help='composition of every run: its nodes in one process (composed) '
                             "or a process each (default: the run's, else composed for "
                             'lockstep, separate for realtime)')
    parser.add_argument('--domain-base', type=int, default=None,
                        help='ROS domain of the first run; run i gets base + i (default: '
                             '$ROS_DOMAIN_ID, else 100)')
    parser.add_argument('--attempts', type=int, default=ATTEMPTS,
                        help='attempts of a run whose bag misses the start or samples of the '
                             f'loop (default {ATTEMPTS})')
    parser.add_argument('--list', action='store_true', help='print the runs and exit')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace the results an --out already holds (refused without)')
    args = parser.parse_args(argv)
    variables = {}
    for item in args.set:
        key, sep, value = item.partition('=')
        if not sep or not key:
            print(f'run_experiments: error: --set {item!r}: expected NAME=VALUE',
                  file=sys.stderr)
            return 2
        variables[key] = value
    if args.attempts < 1:
        print(f'run_experiments: error: --attempts must be >= 1, got {args.attempts}',
              file=sys.stderr)
        return 2
    if args.jobs < 1:
        print(f'run_experiments: error: --jobs must be >= 1, got {args.jobs}', file=sys.stderr)
        return 2
    if args.rate is not None and not 1.0 <= args.rate <= 20000.0:
        print(f'run_experiments: error: --rate must be in [1, 20000] Hz, got {args.rate:g}',
              file=sys.stderr)
        return 2
    try:
        doc = load_experiment_files(args.files, variables)
    except ExperimentFileError as err:
        for line in err.problems:
            print(f'run_experiments: error: {line}', file=sys.stderr)
        return 2
    runs = doc['runs']
    if args.only:
        names = {r['name'] for r in runs}
        unknown = [n for n in args.only if n not in names]
        if unknown:
            print(f'run_experiments: error: --only {", ".join(unknown)}: no such run '
                  f'(runs: {", ".join(sorted(names))})', file=sys.stderr)
            return 2
        runs = [r for r in runs if r['name'] in args.only]
    for r in runs:
        if args.rate is not None:
            r['rate_hz'] = args.rate
        if args.timing is not None:
            r['timing'] = args.timing
        if args.composition is not None:
            r['composition'] = args.composition
    if args.list:
        for r in runs:
            print(f'{r["name"]}: figure {r["figure"]}, profile {r["profile"]}, '
                  f'{r["duration"]:g} s, {r["timing"]} at {r["rate_hz"]:g} Hz, '
                  f'params {", ".join(r["controller_params"])}')
        return 0
    if not args.out:
        print('run_experiments: error: --out DIR is required', file=sys.stderr)
        return 2
    bad = _unreadable(sorted({p for r in runs for p in r['controller_params']}))
    if bad:
        print(f'run_experiments: error: parameter file {bad}', file=sys.stderr)
        return 2
    base = args.domain_base
    if base is None:
        try:
            base = int(os.environ.get('ROS_DOMAIN_ID', '100'))
        except ValueError:
            base = 100
    if not 0 <= base <= 232:
        print(f'run_experiments: error: --domain-base must be in 0..232, got {base}',
              file=sys.stderr)
        return 2
    out = os.path.abspath(args.out)
    refused = _check_out(out, runs, args.overwrite)
    if refused:
        print(f'run_experiments: error: --out {refused}', file=sys.stderr)
        return 2
    jobs = min(args.jobs, len(runs))
    print(f'run_experiments: {len(runs)} run(s) from {", ".join(doc["sources"])}, {jobs} side by '
          f'side, ROS domains {_domain(base, 0)}..{_domain(base, len(runs) - 1)}, '
          f'output {out}', flush=True)
    sched = _Scheduler(runs, out, jobs, base, args.attempts)
    old = {s: signal.signal(s, sched.interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    t0 = time.monotonic()
    try:
        results = sched.run()
        wall = time.monotonic() - t0
        write_atomic(os.path.join(out, 'experiments.json'), json.dumps(
            {'format': 'dob_experiment_index/1', 'sources': doc['sources'], 'jobs': jobs,
             'wall_s': wall, 'runs': results}, indent=1))
    except OSError as err:
        print(f'run_experiments: error: {err.filename or out}: {err.strerror or err} (no '
              'index written)', file=sys.stderr)
        return 1
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    failed = [r for r in results if r['status'] != 'ok']
    print(f'run_experiments: {len(results) - len(failed)}/{len(results)} ok in {wall:.0f} s '
          f'wall ({jobs} side by side)', flush=True)
    if sched.stopping:
        return 130
    for r in failed:
        print(f'run_experiments: {r["name"]} failed: {r["reason"]}', file=sys.stderr)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
