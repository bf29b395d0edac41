# dob_tools/experiments/schema.py - the experiment file format, validated (ROS-free).
"""Experiment files: what to run, as data (format ``dob_experiments/1``).

An experiment file is YAML::

    format: dob_experiments/1
    description: free text
    variables:                  # ${name} in paths; run_experiments --set name=value overrides
      design_dir: design
    parameter_files:            # named controller --params-file files, layered in list order
      base: package://dob_controller/config/paper_dob.yaml
      designed: ${design_dir}/dob_params.yaml
    defaults:                   # any run key (except name); a run's own key replaces it whole
      rate_hz: 1000.0
      controller_params: [base, designed]
    runs:
      - name: fig10_motor_optimal         # unique; the bag directory and the sidecar's name
        figure: fig10                     # optional label: plots and paper values (or null)
        profile: optimal                  # active_profile at start
        duration: 30.0                    # simulated seconds
        reference: {'*': {type: hold, offset: 0.0}}      # per joint name, '*' = every joint
        disturbance:
          side: motor                     # link | motor (one side per run: the simulator's)
          terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5}]
        swap: {at: 20.0, to: optimal}     # optional: set_profile on the running controller
        metrics: [{type: amplitude, frequency: 0.5}]
        compare: {group: fig10_motor, filter: optimal}   # optional binomial/optimal pairing

An entry with ``sweep: {axis: [values], ...}`` stands for the product of its axes, one run per
point, ``${axis}`` in its keys and strings replaced (:mod:`dob_tools.experiments.sweep`).

Every problem is reported as ``FILE: runs[i] (name).key: reason`` (``runs[i].sweep[k]
(name).key`` for the runs of a sweep), with the rules of :mod:`dob_common.checks`. The run keys,
their values and the bounds (file size and YAML nodes, runs, descriptions, run names, the
lengths of a run's lists: :data:`MAX_RUNS`, :data:`MAX_METRICS`, ...) are documented in
``docs/dob_tools.md``, "Experiments as data".
"""

import math
import os
import re

from dob_common.checks import Checker, integer, number, string

from dob_tools.experiments.sweep import expand, grid_size, SweepError

__all__ = ['ExperimentFileError', 'FORMAT', 'METRIC_TYPES', 'load_experiment_file',
           'load_experiment_files', 'resolve_path', 'validate_document']

FORMAT = 'dob_experiments/1'
METRIC_TYPES = ('amplitude', 'max_deviation', 'swap', 'growth')
TERM_TYPES = ('step', 'sinusoid')
SIDES = ('link', 'motor')
TIMINGS = ('lockstep', 'realtime')
COMPOSITIONS = ('composed', 'separate')
TOP_KEYS = ('format', 'description', 'variables', 'parameter_files', 'defaults', 'runs')
_NAME = re.compile(r'^[A-Za-z0-9][A-Za-z0-9_.-]*$')
_RUN_NAME = re.compile(r'^[A-Za-z0-9][A-Za-z0-9_-]{0,99}$')
#: Names in a runner's --out that a run (its bag directory, its sidecar) must not take.
RESERVED_RUN_NAMES = ('experiments', 'logs', 'report')
MAX_RUNS = 1000
#: Longest lists of a run: metrics, disturbance terms, reference joints, controller files.
MAX_METRICS, MAX_TERMS, MAX_REFERENCE_JOINTS, MAX_CONTROLLER_PARAMS = 100, 100, 64, 32
MAX_DESCRIPTION = 4000
_PARAM = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$')
_VAR = re.compile(r'\$\{([A-Za-z_][A-Za-z0-9_]*)\}')

#: Parameters the runner sets itself, with the run key that sets them.
MANAGED_CONTROLLER = {'active_profile': 'profile', 'rate_hz': 'rate_hz',
                      'use_sim_time': '(always false: cycles are timed by the state stamps)'}
MANAGED_SIMULATOR = {'timing_mode': 'timing', 'rate_hz': 'rate_hz', 'max_duration': 'duration',
                     'exit_at_end': '(always true)', 'disturbance.side': 'disturbance',
                     'disturbance.joint': 'disturbance', 'disturbance.type': 'disturbance',
                     'disturbance.amplitude': 'disturbance', 'disturbance.t0': 'disturbance',
                     'disturbance.frequency': 'disturbance', 'disturbance.phase': 'disturbance',
                     'use_sim_time': '(never: the simulator owns /clock)'}


class ExperimentFileError(ValueError):
    """An experiment file is malformed; ``problems`` holds one line per bad key."""

    def __init__(self, problems):
        self.problems = list(problems)
        super().__init__('\n'.join(self.problems))


def resolve_path(text, variables, base_dir):
    """Return the absolute path of ``text`` (``${var}`` of ``variables``, ``package://``).

    A relative path is relative to ``base_dir``; existence is not checked. Raises KeyError
    (the name) for an unknown ``${name}``, LookupError for an unknown ``package://``.
    """
    def sub(m):
        if m.group(1) not in variables:
            raise KeyError(m.group(1))
        return str(variables[m.group(1)])

    text = _VAR.sub(sub, text)
    if text.startswith('package://'):
        from ament_index_python.packages import get_package_share_directory, \
            PackageNotFoundError
        pkg, _, rel = text[len('package://'):].partition('/')
        try:
            return os.path.join(get_package_share_directory(pkg), rel)
        except PackageNotFoundError:
            raise LookupError(f'package {pkg!r} not found') from None
    text = os.path.expanduser(text)
    return os.path.abspath(text if os.path.isabs(text) else os.path.join(base_dir, text))


def text(chk, where, value):
    """Check a description: a string of at most :data:`MAX_DESCRIPTION` characters."""
    if value is not None and (not isinstance(value, str) or len(value) > MAX_DESCRIPTION):
        chk.bad(where, f'must be a string of at most {MAX_DESCRIPTION} characters')
        return None
    return value


def joint(chk, where, value):
    """Check the joint of a disturbance term: a name, ``'*'`` or an index ``>= 0``."""
    if isinstance(value, bool) or not ((isinstance(value, int) and value >= 0) or (
            isinstance(value, str) and (value == '*' or _PARAM.match(value)))):
        chk.bad(where, f"must be a joint name, '*' or an index >= 0, got {value!r}")
    return value


def overrides(managed):
    """Return the rule of parameter overrides ``{name: value}``; ``managed`` are refused."""
    def rule(chk, where, value):
        out = {}
        for key, val in chk.mapping(where, value).items():
            if not isinstance(key, str) or not _PARAM.match(key):
                chk.bad(f'{where}.{key}', 'not a ROS parameter name')
            elif key in managed:
                chk.bad(f'{where}.{key}', f'set by the runner; use the run key {managed[key]}')
            elif not _param_value_ok(val):
                chk.bad(f'{where}.{key}', 'must be a finite scalar or a non-empty list of one '
                                          f'type, got {val!r}')
            else:
                out[key] = val
        return out
    return rule


def _param_value_ok(value):
    if isinstance(value, float) and not math.isfinite(value):
        return False
    if isinstance(value, (bool, int, float, str)):
        return True
    if isinstance(value, list) and value:
        kinds = {bool if isinstance(v, bool) else float if isinstance(v, (int, float)) else
                 str if isinstance(v, str) else None for v in value}
        return len(kinds) == 1 and None not in kinds and all(
            not isinstance(v, float) or math.isfinite(v) for v in value)
    return False


_POSITIVE = number(lo=0.0, lo_open=True)
REFERENCE_RULES = dict({'type': string()}, **{k: number() for k in (
    'amplitude', 'frequency', 'offset', 'phase', 'step_time', 'step_value')})
TERM_RULES = {'joint': joint, 'type': string(TERM_TYPES, required=True),
              'amplitude': number(default=0.0), 'frequency': number(lo=0.0, default=0.0),
              't0': number(lo=0.0, default=0.0), 'phase': number(default=0.0)}
METRIC_RULES = {
    'amplitude': {'type': string(), 'frequency': number(0.0, True, required='required [rad/s]'),
                  'periods': integer(1, 1)},
    'max_deviation': {'type': string(), 't_step': number(lo=0.0)},
    'swap': {'type': string(), 'frequency': number(0.0, True, required='required [rad/s]'),
             'window': number(0.0, True, default=1.0)},
    'growth': {'type': string(), 't_start': number(lo=0.0, required='required [s]'),
               'window': number(0.0, True, default=20.0),
               'segment': number(0.0, True, default=2.0)}}
SWAP_RULES = {'at': number(lo=0.0, required='required [s]'),
              'to': string(pattern=_PARAM, required=True)}
COMPARE_RULES = {'group': string(pattern=_NAME, required=True),
                 'filter': string(('binomial', 'optimal'), required=True)}
#: The run keys checked by a rule alone (the others below need the run around them).
RUN_RULES = {'figure': string(pattern=_NAME), 'description': text,
             'profile': string(pattern=_PARAM, required=True),
             'duration': number(0.0, True, required='required [s]'),
             'rate_hz': number(lo=1.0, hi=20000.0, default=1000.0),
             'timing': string(TIMINGS, default='lockstep'),
             'composition': string(COMPOSITIONS),
             'excitation': overrides(MANAGED_CONTROLLER),
             'controller': overrides(MANAGED_CONTROLLER),
             'simulator': overrides(MANAGED_SIMULATOR)}
RUN_KEYS = ('name', *RUN_RULES, 'controller_params', 'reference', 'disturbance', 'swap',
            'metrics', 'compare')


def _reference(chk, where, value):
    out = {}
    joints = chk.mapping(where, value)
    if not chk.at_most(where, joints, MAX_REFERENCE_JOINTS, 'joints'):
        return out
    for name, fields in joints.items():
        if not isinstance(name, str) or not (name == '*' or _PARAM.match(name)):
            chk.bad(f'{where}.{name}', "must be a joint name or '*'")
            continue
        out[name] = chk.fields(f'{where}.{name}', fields, REFERENCE_RULES, given_only=True)
    return out


def _disturbance(chk, where, value):
    if value is None:
        return None
    d = chk.mapping(where, value)
    chk.unknown(where, d, ('side', 'terms'))
    terms = d.get('terms')
    if not isinstance(terms, list) or not terms:
        chk.bad(f'{where}.terms', 'must be a non-empty list of terms')
        terms = []
    elif not chk.at_most(f'{where}.terms', terms, MAX_TERMS, 'terms'):
        terms = []
    return {'side': string(SIDES, required=True)(chk, f'{where}.side', d.get('side')),
            'terms': [chk.fields(f'{where}.terms[{i}]', t, TERM_RULES)
                      for i, t in enumerate(terms)]}


def _metrics(chk, where, value, run):
    if value is None:
        return []
    if not isinstance(value, list):
        chk.bad(where, 'must be a list of metrics')
        return []
    if not chk.at_most(where, value, MAX_METRICS, 'metrics'):
        return []
    out = []
    for i, m in enumerate(value):
        w = f'{where}[{i}]'
        m = chk.mapping(w, m)
        kind = string(METRIC_TYPES, required=True)(chk, f'{w}.type', m.get('type'))
        if kind not in METRIC_RULES:
            continue
        if kind == 'max_deviation' and m.get('t_step') is None:
            steps = [t['t0'] for t in (run['disturbance'] or {}).get('terms', [])
                     if t['type'] == 'step' and t['t0'] is not None]
            if not steps:
                chk.bad(f'{w}.t_step', 'required when the run has no step disturbance')
            m = dict(m, t_step=min(steps) if steps else None)
        if kind == 'swap' and run['swap'] is None:
            chk.bad(w, 'a swap metric needs the run key swap')
        out.append(chk.fields(w, m, METRIC_RULES[kind]))
        g = out[-1]
        if kind == 'growth' and None not in (g['t_start'], run['duration']) \
                and g['t_start'] + 2 * g['window'] > run['duration']:
            chk.bad(w, f'needs t_start + 2 window <= duration ({run["duration"]:g} s)')
    return out


def _run_name(chk, where, name):
    name = string(required=True)(chk, where, name)
    if name and not _RUN_NAME.match(name):
        chk.bad(where, f'{name[:100]!r} is not a plain name (letters, digits, _ and -, at '
                'most 100 characters)')
        return None
    if name and name.lower() in RESERVED_RUN_NAMES:
        chk.bad(where, f'{name!r} is taken by a file of the runner in --out '
                f'({", ".join(RESERVED_RUN_NAMES)})')
        return None
    return name


def _controller_params(chk, where, params, files, variables, base_dir):
    params = [params] if isinstance(params, str) else params
    if not isinstance(params, list) or not params:
        chk.bad(where, 'must be a non-empty list of parameter_files names or paths')
        return []
    if not chk.at_most(where, params, MAX_CONTROLLER_PARAMS, 'files'):
        return []
    out = []
    for i, p in enumerate(params):
        if not isinstance(p, str) or not p:
            chk.bad(f'{where}[{i}]', f'must be a name or a path, got {p!r}')
            continue
        path = files.get(p) or _path(chk, f'{where}[{i}]', p, variables, base_dir)
        if path:
            out.append(path)
    return out


def _path(chk, where, text, variables, base_dir):
    try:
        return resolve_path(text, variables, base_dir)
    except KeyError as err:
        chk.bad(where, f'unknown variable ${{{err}}}')
    except LookupError as err:
        chk.bad(where, str(err))
    return None


def _run(chk, where, entry, defaults, files, variables, base_dir):
    entry = chk.mapping(where, entry)
    merged = {**defaults, **entry}
    name = _run_name(chk, f'{where}.name', entry.get('name'))
    where = f'{where} ({name})' if name else where
    chk.unknown(where, merged, RUN_KEYS)
    run = {'name': name}
    run.update(chk.fields(where, {k: v for k, v in merged.items() if k in RUN_RULES},
                          RUN_RULES))
    run['controller_params'] = _controller_params(
        chk, f'{where}.controller_params', merged.get('controller_params', []), files,
        variables, base_dir)
    run['reference'] = _reference(chk, f'{where}.reference', merged.get('reference'))
    run['disturbance'] = _disturbance(chk, f'{where}.disturbance', merged.get('disturbance'))
    run['swap'] = None
    if merged.get('swap') is not None:
        run['swap'] = chk.fields(f'{where}.swap', merged['swap'], SWAP_RULES)
        at, end = run['swap']['at'], run['duration']
        if at is not None and end is not None and at >= end:
            chk.bad(f'{where}.swap.at', f'must be before the end of the run ({end:g} s), got '
                                        f'{at:g}')
    for key in run['excitation']:
        if key in run['controller']:
            chk.bad(f'{where}.excitation.{key}', 'also set in controller')
    run['metrics'] = _metrics(chk, f'{where}.metrics', merged.get('metrics'), run)
    run['compare'] = None if merged.get('compare') is None else \
        chk.fields(f'{where}.compare', merged['compare'], COMPARE_RULES)
    run['side'] = (run['disturbance'] or {}).get('side')
    return run


def _entries(chk, runs):
    """``[(where, entry)]`` of the file's runs with every sweep expanded (its size bounded)."""
    if not isinstance(runs, list) or not runs:
        chk.bad('runs', 'must be a non-empty list of runs')
        return []
    total, ok = 0, True
    for i, entry in enumerate(runs):
        try:
            total += grid_size(entry['sweep']) if isinstance(entry, dict) and 'sweep' in entry \
                else 1
        except SweepError as err:
            chk.bad(f'runs[{i}].sweep', str(err))
            ok = False
    if total > MAX_RUNS:
        chk.bad('runs', f'{total} runs (sweeps expanded), at most {MAX_RUNS}')
    if total > MAX_RUNS or not ok:
        return []
    out = []
    for i, entry in enumerate(runs):
        if not (isinstance(entry, dict) and 'sweep' in entry):
            out.append((f'runs[{i}]', entry))
            continue
        try:
            out += [(f'runs[{i}].sweep[{k}]', e) for k, e in enumerate(expand(entry))]
        except SweepError as err:
            chk.bad(f'runs[{i}].sweep', str(err))
    return out


def validate_document(doc, source='<experiments>', variables=None, base_dir='.'):
    """Validate a parsed experiment file ``doc``; return its normalised form.

    ``source`` names the file in the messages, ``variables`` override the file's,
    ``base_dir`` is the directory of relative paths. Returns ``source``, ``description``,
    ``variables``, ``parameter_files`` (name -> absolute path) and ``runs`` (normalised run
    dicts, keys as in the module docstring plus ``side``, every sweep expanded). Raises
    ExperimentFileError with one line per bad key.
    """
    chk = Checker(source)
    if not isinstance(doc, dict):
        raise ExperimentFileError([f'{source}: top level must be a mapping with format: '
                                   f'{FORMAT} and runs:'])
    chk.unknown('', doc, TOP_KEYS)
    if doc.get('format') != FORMAT:
        chk.bad('format', f'must be {FORMAT!r}, got {doc.get("format")!r}')
    var = {}
    for key, val in chk.mapping('variables', doc.get('variables')).items():
        if not isinstance(val, (str, int, float)) or isinstance(val, bool):
            chk.bad(f'variables.{key}', f'must be a string or a number, got {val!r}')
        var[str(key)] = val
    var.update(variables or {})
    files = {}
    for key, val in chk.mapping('parameter_files', doc.get('parameter_files')).items():
        if not isinstance(val, str) or not val:
            chk.bad(f'parameter_files.{key}', f'must be a path, got {val!r}')
            continue
        files[str(key)] = _path(chk, f'parameter_files.{key}', val, var, base_dir)
    defaults = chk.mapping('defaults', doc.get('defaults'))
    if 'name' in defaults:
        chk.bad('defaults.name', 'a name is per run')
        defaults = {k: v for k, v in defaults.items() if k != 'name'}
    out, seen = [], {}
    for where, entry in _entries(chk, doc.get('runs')):
        run = _run(chk, where, entry, defaults, files, var, base_dir)
        if run['name'] in seen:
            chk.bad(f'{where}.name', f'{run["name"]!r} already used by {seen[run["name"]]}')
        elif run['name']:
            seen[run['name']] = where
        out.append(run)
    description = text(chk, 'description', doc.get('description'))
    if chk.problems:
        raise ExperimentFileError(chk.problems)
    return {'source': source, 'description': description, 'variables': var,
            'parameter_files': files, 'runs': out}


def load_experiment_file(path, variables=None):
    """Read and validate one experiment file (:func:`validate_document`).

    Raises ExperimentFileError if the file cannot be read, is not YAML or is malformed.
    """
    from dob_common.files import InputFileError, load_yaml
    try:
        doc = load_yaml(path)
    except InputFileError as err:
        raise ExperimentFileError([str(err)]) from None
    return validate_document(doc, source=path, variables=variables,
                             base_dir=os.path.dirname(os.path.abspath(path)))


def load_experiment_files(paths, variables=None):
    """Read several experiment files; run names must be unique across them.

    Returns ``{'sources': [files], 'runs': [every run, in file order, with its source]}``.
    """
    runs, problems, where = [], [], {}
    for path in paths:
        try:
            doc = load_experiment_file(path, variables)
        except ExperimentFileError as err:
            problems += err.problems
            continue
        for run in doc['runs']:
            if run['name'] in where:
                problems.append(f'{path}: run {run["name"]!r} also in {where[run["name"]]}')
                continue
            where[run['name']] = path
            run['source'] = os.path.abspath(path)
            runs.append(run)
    if problems:
        raise ExperimentFileError(problems)
    return {'sources': [os.path.abspath(p) for p in paths], 'runs': runs}
