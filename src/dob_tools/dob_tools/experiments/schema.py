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

Run keys (all validated, every problem reported as ``FILE: runs[i] (name).key: reason``):

``name`` (required), ``figure``, ``description``, ``profile`` (required), ``duration``
(required, > 0 s), ``rate_hz`` (default 1000), ``timing`` (``lockstep`` | ``realtime``),
``composition`` (``composed``: the recorder, controller and simulator in one process;
``separate``: a process each; default composed for lockstep runs, separate for real time),
``controller_params`` (list of ``parameter_files`` names or paths), ``reference``
(``{joint or '*': {type, amplitude, frequency, offset, phase, step_time, step_value}}`` ->
``<joint>.reference.*``), ``disturbance`` (``{side, terms: [{joint, type: step|sinusoid,
amplitude, frequency, t0, phase}]}``; ``joint`` is a name of the arm, ``'*'`` or an index),
``swap`` (``{at, to}``), ``excitation`` (controller parameters for an excitation signal, e.g.
for identification: passed unchanged as ``--ros-args -p name:=value``), ``controller`` and
``simulator`` (further parameter overrides of the two nodes; keys the run sets itself are
refused with the run key to use instead), ``metrics`` (list: ``{type: amplitude, frequency,
periods}``, ``{type: max_deviation, t_step}``, ``{type: swap, frequency, window}``) and
``compare`` (``{group, filter}``: runs of one group with ``filter`` binomial and optimal form the
binomial/optimal ratio rows of the report).

Bounds (checked before any run is planned; refusals name the key): the file at most 4 MiB and
200000 YAML nodes once its aliases are expanded (:func:`dob_common.files.load_yaml`); at most
1000 runs; ``description`` (file or run) a string of at most 4000 characters; a run ``name`` a
plain name of at most 100 characters (letters, digits, ``_``, ``-``; starting with a letter or
digit) and not one of the runner's own files in ``--out`` (``experiments``, ``logs``,
``report``, case-insensitive).
"""

import math
import os
import re

__all__ = ['ExperimentFileError', 'FORMAT', 'METRIC_TYPES', 'load_experiment_file',
           'load_experiment_files', 'resolve_path', 'validate_document']

FORMAT = 'dob_experiments/1'
METRIC_TYPES = ('amplitude', 'max_deviation', 'swap')
REFERENCE_FIELDS = ('type', 'amplitude', 'frequency', 'offset', 'phase', 'step_time',
                    'step_value')
TERM_TYPES = ('step', 'sinusoid')
TERM_FIELDS = ('joint', 'type', 'amplitude', 'frequency', 't0', 'phase')
SIDES = ('link', 'motor')
TIMINGS = ('lockstep', 'realtime')
COMPOSITIONS = ('composed', 'separate')
RUN_KEYS = ('name', 'figure', 'description', 'profile', 'duration', 'rate_hz', 'timing',
            'composition', 'controller_params', 'reference', 'disturbance', 'swap', 'excitation',
            'controller', 'simulator', 'metrics', 'compare')
TOP_KEYS = ('format', 'description', 'variables', 'parameter_files', 'defaults', 'runs')
_NAME = re.compile(r'^[A-Za-z0-9][A-Za-z0-9_.-]*$')
_RUN_NAME = re.compile(r'^[A-Za-z0-9][A-Za-z0-9_-]{0,99}$')
#: Names in a runner's --out that a run (its bag directory, its sidecar) must not take.
RESERVED_RUN_NAMES = ('experiments', 'logs', 'report')
MAX_RUNS = 1000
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


def _finite(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def resolve_path(text, variables, base_dir):
    """Expand ``${var}`` and ``package://pkg/rel``; make a relative path relative to base_dir.

    Parameters
    ----------
    text : str
        Path as written in the file.
    variables : dict
        Values of ``${name}``.
    base_dir : str
        Directory of the experiment file.

    Returns
    -------
    str
        Absolute path (not checked for existence).

    Raises
    ------
    KeyError
        For an unknown ``${name}`` (the name).
    LookupError
        For a ``package://`` of an unknown package.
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


class _Checker:
    """Collects problems as ``prefix.key: reason`` lines."""

    def __init__(self, source):
        self.source = source
        self.problems = []

    def bad(self, where, reason):
        self.problems.append(f'{self.source}: {where}: {reason}')

    def unknown(self, where, mapping, allowed):
        for key in mapping:
            if key not in allowed:
                self.bad(f'{where}.{key}' if where else str(key),
                         f'unknown key (allowed: {", ".join(allowed)})')

    def number(self, where, value, lo=None, lo_open=False, hi=None, default=None):
        if value is None:
            return default
        if not _finite(value):
            self.bad(where, f'must be a finite number, got {value!r}')
            return default
        value = float(value)
        if lo is not None and (value < lo or (lo_open and value == lo)):
            self.bad(where, f'must be {">" if lo_open else ">="} {lo:g}, got {value:g}')
        if hi is not None and value > hi:
            self.bad(where, f'must be <= {hi:g}, got {value:g}')
        return value

    def string(self, where, value, choices=None, pattern=None, required=False):
        if value is None:
            if required:
                self.bad(where, 'required')
            return None
        if not isinstance(value, str) or not value:
            self.bad(where, f'must be a non-empty string, got {value!r}')
            return None
        if choices and value not in choices:
            self.bad(where, f'must be one of {", ".join(choices)}, got {value!r}')
        if pattern is not None and not pattern.match(value):
            self.bad(where, f'{value!r} is not a valid name')
        return value

    def mapping(self, where, value):
        if value is None:
            return {}
        if not isinstance(value, dict):
            self.bad(where, f'must be a mapping, got {type(value).__name__}')
            return {}
        return value


def _param_value_ok(value):
    scalar = (bool, int, float, str)
    if isinstance(value, float) and not math.isfinite(value):
        return False
    if isinstance(value, scalar):
        return True
    if isinstance(value, list) and value:
        kinds = {bool if isinstance(v, bool) else float if isinstance(v, (int, float)) else
                 str if isinstance(v, str) else None for v in value}
        return len(kinds) == 1 and None not in kinds and all(
            not isinstance(v, float) or math.isfinite(v) for v in value)
    return False


def _overrides(chk, where, value, managed):
    out = {}
    for key, val in chk.mapping(where, value).items():
        if not isinstance(key, str) or not _PARAM.match(key):
            chk.bad(f'{where}.{key}', 'not a ROS parameter name')
            continue
        if key in managed:
            chk.bad(f'{where}.{key}', f'set by the runner; use the run key {managed[key]}')
            continue
        if not _param_value_ok(val):
            chk.bad(f'{where}.{key}', f'must be a finite scalar or a non-empty list of one '
                                      f'type, got {val!r}')
            continue
        out[key] = val
    return out


def _reference(chk, where, value):
    out = {}
    for joint, fields in chk.mapping(where, value).items():
        w = f'{where}.{joint}'
        if not isinstance(joint, str) or not (joint == '*' or _PARAM.match(joint)):
            chk.bad(w, "must be a joint name or '*'")
            continue
        fields = chk.mapping(w, fields)
        chk.unknown(w, fields, REFERENCE_FIELDS)
        ref = {}
        for key in REFERENCE_FIELDS:
            if key not in fields:
                continue
            if key == 'type':
                ref[key] = chk.string(f'{w}.type', fields[key])
            else:
                ref[key] = chk.number(f'{w}.{key}', fields[key])
        out[joint] = ref
    return out


def _disturbance(chk, where, value):
    if value is None:
        return None
    d = chk.mapping(where, value)
    chk.unknown(where, d, ('side', 'terms'))
    side = chk.string(f'{where}.side', d.get('side'), SIDES, required=True)
    terms = d.get('terms')
    if not isinstance(terms, list) or not terms:
        chk.bad(f'{where}.terms', 'must be a non-empty list of terms')
        terms = []
    out = []
    for i, term in enumerate(terms):
        w = f'{where}.terms[{i}]'
        term = chk.mapping(w, term)
        chk.unknown(w, term, TERM_FIELDS)
        joint = term.get('joint')
        if isinstance(joint, bool) or not (
                (isinstance(joint, int) and joint >= 0)
                or (isinstance(joint, str) and (joint == '*' or _PARAM.match(joint)))):
            chk.bad(f'{w}.joint', f"must be a joint name, '*' or an index >= 0, got {joint!r}")
        out.append({'joint': joint,
                    'type': chk.string(f'{w}.type', term.get('type'), TERM_TYPES,
                                       required=True),
                    'amplitude': chk.number(f'{w}.amplitude', term.get('amplitude'),
                                            default=0.0),
                    'frequency': chk.number(f'{w}.frequency', term.get('frequency'), lo=0.0,
                                            default=0.0),
                    't0': chk.number(f'{w}.t0', term.get('t0'), lo=0.0, default=0.0),
                    'phase': chk.number(f'{w}.phase', term.get('phase'), default=0.0)})
    return {'side': side, 'terms': out}


def _metrics(chk, where, value, run):
    if value is None:
        return []
    if not isinstance(value, list):
        chk.bad(where, 'must be a list of metrics')
        return []
    out = []
    for i, m in enumerate(value):
        w = f'{where}[{i}]'
        m = chk.mapping(w, m)
        kind = chk.string(f'{w}.type', m.get('type'), METRIC_TYPES, required=True)
        if kind == 'amplitude':
            chk.unknown(w, m, ('type', 'frequency', 'periods'))
            periods = m.get('periods', 1)
            if isinstance(periods, bool) or not isinstance(periods, int) or periods < 1:
                chk.bad(f'{w}.periods', f'must be an integer >= 1, got {periods!r}')
            out.append({'type': kind, 'periods': periods,
                        'frequency': chk.number(f'{w}.frequency', m.get('frequency'), lo=0.0,
                                                lo_open=True) if 'frequency' in m
                        else chk.bad(f'{w}.frequency', 'required [rad/s]')})
        elif kind == 'max_deviation':
            chk.unknown(w, m, ('type', 't_step'))
            t_step = m.get('t_step')
            if t_step is None:
                steps = [t['t0'] for t in (run.get('disturbance') or {}).get('terms', [])
                         if t['type'] == 'step']
                if not steps:
                    chk.bad(f'{w}.t_step', 'required when the run has no step disturbance')
                t_step = min(steps) if steps else None
            out.append({'type': kind, 't_step': chk.number(f'{w}.t_step', t_step, lo=0.0)})
        elif kind == 'swap':
            chk.unknown(w, m, ('type', 'frequency', 'window'))
            if run.get('swap') is None:
                chk.bad(w, 'a swap metric needs the run key swap')
            if 'frequency' not in m:
                chk.bad(f'{w}.frequency', 'required [rad/s]')
            out.append({'type': kind,
                        'frequency': chk.number(f'{w}.frequency', m.get('frequency'), lo=0.0,
                                                lo_open=True),
                        'window': chk.number(f'{w}.window', m.get('window'), lo=0.0,
                                             lo_open=True, default=1.0)})
    return out


def _description(chk, where, value):
    if value is None:
        return None
    if not isinstance(value, str) or len(value) > MAX_DESCRIPTION:
        chk.bad(where, f'must be a string of at most {MAX_DESCRIPTION} characters')
        return None
    return value


def _run(chk, where, entry, defaults, files, variables, base_dir):
    entry = chk.mapping(where, entry)
    merged = dict(defaults)
    merged.update(entry)
    name = chk.string(f'{where}.name', entry.get('name'), required=True)
    if name and not _RUN_NAME.match(name):
        chk.bad(f'{where}.name', f'{name[:100]!r} is not a plain name (letters, digits, _ '
                'and -, at most 100 characters)')
        name = None
    elif name and name.lower() in RESERVED_RUN_NAMES:
        chk.bad(f'{where}.name', f'{name!r} is taken by a file of the runner in --out '
                f'({", ".join(RESERVED_RUN_NAMES)})')
        name = None
    if name:
        where = f'{where} ({name})'
    chk.unknown(where, merged, RUN_KEYS)
    run = {'name': name}
    run['figure'] = chk.string(f'{where}.figure', merged.get('figure'), pattern=_NAME)
    run['description'] = _description(chk, f'{where}.description', merged.get('description'))
    run['profile'] = chk.string(f'{where}.profile', merged.get('profile'), pattern=_PARAM,
                                required=True)
    run['duration'] = chk.number(f'{where}.duration', merged.get('duration'), lo=0.0,
                                 lo_open=True)
    if run['duration'] is None:
        chk.bad(f'{where}.duration', 'required [s]')
    run['rate_hz'] = chk.number(f'{where}.rate_hz', merged.get('rate_hz', 1000.0), lo=1.0,
                                hi=20000.0)
    run['timing'] = chk.string(f'{where}.timing', merged.get('timing', 'lockstep'), TIMINGS)
    run['composition'] = chk.string(f'{where}.composition', merged.get('composition'),
                                    COMPOSITIONS)
    params = merged.get('controller_params', [])
    if isinstance(params, str):
        params = [params]
    if not isinstance(params, list) or not params:
        chk.bad(f'{where}.controller_params', 'must be a non-empty list of parameter_files '
                                              'names or paths')
        params = []
    run['controller_params'] = []
    for i, p in enumerate(params):
        if not isinstance(p, str) or not p:
            chk.bad(f'{where}.controller_params[{i}]', f'must be a name or a path, got {p!r}')
        elif p in files:
            run['controller_params'].append(files[p])
        else:
            try:
                run['controller_params'].append(resolve_path(p, variables, base_dir))
            except KeyError as err:
                chk.bad(f'{where}.controller_params[{i}]', f'unknown variable ${{{err}}}')
            except LookupError as err:
                chk.bad(f'{where}.controller_params[{i}]', str(err))
    run['reference'] = _reference(chk, f'{where}.reference', merged.get('reference'))
    run['disturbance'] = _disturbance(chk, f'{where}.disturbance', merged.get('disturbance'))
    swap = merged.get('swap')
    run['swap'] = None
    if swap is not None:
        s = chk.mapping(f'{where}.swap', swap)
        chk.unknown(f'{where}.swap', s, ('at', 'to'))
        at = chk.number(f'{where}.swap.at', s.get('at'), lo=0.0)
        if at is None:
            chk.bad(f'{where}.swap.at', 'required [s]')
        elif run['duration'] is not None and at >= run['duration']:
            chk.bad(f'{where}.swap.at', f'must be before the end of the run '
                                        f'({run["duration"]:g} s), got {at:g}')
        run['swap'] = {'at': at, 'to': chk.string(f'{where}.swap.to', s.get('to'),
                                                  pattern=_PARAM, required=True)}
    run['excitation'] = _overrides(chk, f'{where}.excitation', merged.get('excitation'),
                                   MANAGED_CONTROLLER)
    run['controller'] = _overrides(chk, f'{where}.controller', merged.get('controller'),
                                   MANAGED_CONTROLLER)
    run['simulator'] = _overrides(chk, f'{where}.simulator', merged.get('simulator'),
                                  MANAGED_SIMULATOR)
    for key in run['excitation']:
        if key in run['controller']:
            chk.bad(f'{where}.excitation.{key}', 'also set in controller')
    run['metrics'] = _metrics(chk, f'{where}.metrics', merged.get('metrics'), run)
    compare = merged.get('compare')
    run['compare'] = None
    if compare is not None:
        c = chk.mapping(f'{where}.compare', compare)
        chk.unknown(f'{where}.compare', c, ('group', 'filter'))
        run['compare'] = {
            'group': chk.string(f'{where}.compare.group', c.get('group'), pattern=_NAME,
                                required=True),
            'filter': chk.string(f'{where}.compare.filter', c.get('filter'),
                                 ('binomial', 'optimal'), required=True)}
    run['side'] = (run['disturbance'] or {}).get('side')
    return run


def validate_document(doc, source='<experiments>', variables=None, base_dir='.'):
    """Validate a parsed experiment file; return its normalised form.

    Parameters
    ----------
    doc : object
        The parsed YAML.
    source : str
        File name for the messages.
    variables : dict, optional
        ``${name}`` values that override the file's ``variables``.
    base_dir : str
        Directory that relative paths are relative to.

    Returns
    -------
    dict
        ``source``, ``description``, ``variables``, ``parameter_files`` (name -> absolute
        path), ``runs`` (list of normalised run dicts, keys as in the module docstring plus
        ``side``).

    Raises
    ------
    ExperimentFileError
        With one line per bad key.
    """
    chk = _Checker(source)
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
        try:
            files[str(key)] = resolve_path(val, var, base_dir)
        except KeyError as err:
            chk.bad(f'parameter_files.{key}', f'unknown variable ${{{err}}}')
        except LookupError as err:
            chk.bad(f'parameter_files.{key}', str(err))
    defaults = chk.mapping('defaults', doc.get('defaults'))
    if 'name' in defaults:
        chk.bad('defaults.name', 'a name is per run')
        defaults = {k: v for k, v in defaults.items() if k != 'name'}
    runs = doc.get('runs')
    if not isinstance(runs, list) or not runs:
        chk.bad('runs', 'must be a non-empty list of runs')
        runs = []
    elif len(runs) > MAX_RUNS:
        chk.bad('runs', f'{len(runs)} runs, at most {MAX_RUNS}')
        runs = []
    out, seen = [], {}
    for i, entry in enumerate(runs):
        run = _run(chk, f'runs[{i}]', entry, defaults, files, var, base_dir)
        if run['name'] in seen:
            chk.bad(f'runs[{i}].name',
                    f'{run["name"]!r} already used by runs[{seen[run["name"]]}]')
        elif run['name']:
            seen[run['name']] = i
        out.append(run)
    description = _description(chk, 'description', doc.get('description'))
    if chk.problems:
        raise ExperimentFileError(chk.problems)
    return {'source': source, 'description': description, 'variables': var,
            'parameter_files': files, 'runs': out}


def load_experiment_file(path, variables=None):
    """Read and validate one experiment file (see :func:`validate_document`).

    Raises
    ------
    ExperimentFileError
        If the file cannot be read, is not YAML or is malformed (one line per problem).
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

    Returns
    -------
    dict
        ``sources`` (list of files) and ``runs`` (all runs, in file order, each with
        ``source``).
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
