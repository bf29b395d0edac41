# dob_tools/analysis/sidecars.py - the JSON sidecars of run_experiments and what a run used.
"""Load and check the sidecars ``<out>/<name>.json`` of ``run_experiments``.

A sidecar (format ``dob_experiment_sidecar/1``) holds the run's entry of the experiment file,
the live controller parameters (``live_parameters.start`` / ``.end``, read from the
controller's parameter services), the command lines of the processes and their exit statuses.
:func:`simulator_parameters` returns the ``-p name:=value`` parameters the simulator was
started with (its arm file and payload, among others).
"""

import glob
import json
import math
import os

from dob_common.files import InputFileError, parse_yaml, read_regular

__all__ = ['AnalysisError', 'SIDECAR_FORMAT', 'load_sidecar', 'load_sidecars',
           'simulator_parameters']


class AnalysisError(ValueError):
    """Bad input of the analysis (missing directory, no experiment, malformed sidecar)."""


SIDECAR_FORMAT = 'dob_experiment_sidecar/1'
MAX_SIDECAR_BYTES = 64 * 1024 * 1024     # one sidecar <name>.json
_METRIC_FIELDS = {'amplitude': ('frequency', 'periods'), 'max_deviation': ('t_step',),
                  'swap': ('frequency', 'window'), 'growth': ('t_start', 'window', 'segment')}


def _check_sidecar(path, car):
    """Raise :class:`AnalysisError` naming ``path`` and the key if ``car`` is malformed."""
    def bad(key, why):
        raise AnalysisError(f'{path}: {key}: {why}')

    if car.get('format') != SIDECAR_FORMAT:
        bad('format', f'must be {SIDECAR_FORMAT!r}, got {car.get("format")!r} (re-run the '
                      'experiment with run_experiments)')
    for key in ('name', 'status'):
        if not isinstance(car.get(key), str) or not car[key]:
            bad(key, f'must be a non-empty string, got {car.get(key)!r}')
    run = car.get('run')
    if not isinstance(run, dict):
        bad('run', 'must be the run entry (a mapping)')
    metrics = run.get('metrics')
    if not isinstance(metrics, list):
        bad('run.metrics', f'must be a list, got {metrics!r}')
    for i, m in enumerate(metrics):
        kind = m.get('type') if isinstance(m, dict) else None
        if kind not in _METRIC_FIELDS:
            bad(f'run.metrics[{i}].type', f'must be one of {", ".join(_METRIC_FIELDS)}, got '
                                          f'{kind!r}')
        for key in _METRIC_FIELDS[kind]:
            v = m.get(key, {'periods': 1, 'window': 1.0, 'segment': 2.0}.get(key))
            if key == 'periods':
                if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                    bad(f'run.metrics[{i}].periods', f'must be an integer >= 1, got {v!r}')
            elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0 or (key not in ('t_step', 't_start') and v == 0):
                bad(f'run.metrics[{i}].{key}', f'must be a finite number > 0, got {v!r}')
        if kind == 'swap' and not isinstance(run.get('swap'), dict):
            bad('run.swap', 'a swap metric needs the swap of the run')
    if car['name'] != os.path.splitext(os.path.basename(path))[0]:
        bad('name', f'{car["name"]!r} does not match the file name')


def load_sidecar(path):
    """Return the checked sidecar ``path`` (``<out>/<name>.json`` beside the bag ``<name>/``).

    Raises
    ------
    AnalysisError
        If the file is missing, not a regular file, not JSON or not a sidecar (names the file
        and the key).
    """
    try:
        car = json.loads(read_regular(path, MAX_SIDECAR_BYTES))
    except InputFileError as err:
        raise AnalysisError(str(err)) from None
    except ValueError as err:
        raise AnalysisError(f'{path}: not JSON: {err}') from None
    if not isinstance(car, dict):
        raise AnalysisError(f'{path}: must be a JSON object (a sidecar)')
    _check_sidecar(path, car)
    car['_path'] = path
    return car


def load_sidecars(out_dir):
    """Return the sidecars of ``run_experiments`` in ``out_dir``, sorted by run name.

    Parameters
    ----------
    out_dir : str
        Directory holding ``<name>.json`` and ``<name>/``.

    Returns
    -------
    list of dict
        One sidecar per run; JSON files that are not sidecars (``results.json``,
        ``experiments.json``) are skipped.

    Raises
    ------
    AnalysisError
        If ``out_dir`` does not exist or holds no sidecar, or a sidecar is malformed (names the
        file and the key).
    """
    if not os.path.isdir(out_dir):
        raise AnalysisError(f'{out_dir}: ' + ('not a directory' if os.path.exists(out_dir)
                                              else 'no such directory'))
    cars = []
    for path in sorted(glob.glob(os.path.join(out_dir, '*.json'))):
        stem = os.path.splitext(path)[0]
        try:
            car = json.loads(read_regular(path, MAX_SIDECAR_BYTES))
        except InputFileError as err:
            raise AnalysisError(str(err)) from None
        except ValueError as err:
            if os.path.isdir(stem):
                raise AnalysisError(f'{path}: not JSON: {err}') from None
            continue
        if not isinstance(car, dict):
            if os.path.isdir(stem):
                raise AnalysisError(f'{path}: must be a JSON object (a sidecar)')
            continue
        if not str(car.get('format', '')).startswith('dob_experiment_sidecar') and not (
                os.path.isdir(stem) and 'name' in car):
            continue
        _check_sidecar(path, car)
        car['_path'] = path
        cars.append(car)
    if not cars:
        raise AnalysisError(f'{out_dir}: no experiment (no sidecar <name>.json of '
                            'run_experiments)')
    return cars


def simulator_parameters(sidecar):
    """Return the parameters the run's simulator was started with (``-p name:=value``).

    Parameters
    ----------
    sidecar : dict
        One sidecar of :func:`load_sidecars`.

    Returns
    -------
    dict
        ``{name: value}`` from the simulator's command line in ``processes.simulator.argv``
        (values parsed as YAML, as ``ros2 run`` does), over the run entry's ``simulator``
        mapping; empty when the sidecar has neither. Parameters not given there had the
        simulator's defaults.
    """
    run = sidecar.get('run') or {}
    out = dict(run.get('simulator') or {})
    argv = (((sidecar.get('processes') or {}).get('simulator') or {}).get('argv')) or []
    for flag, arg in zip(argv, argv[1:]):
        if flag == '-p' and ':=' in str(arg):
            name, text = str(arg).split(':=', 1)
            try:
                out[name] = parse_yaml(text, f'simulator argument {name}', 10_000)
            except InputFileError:
                out[name] = text        # not YAML (or an alias chain): the text as given
    return out
