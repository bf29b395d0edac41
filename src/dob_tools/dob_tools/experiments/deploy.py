# dob_tools/experiments/deploy.py - a parameter file from the designer's record (ROS-free).
"""Write a controller ``--params-file`` with filters chosen from ``design_record.json``.

``design_qfilter`` writes its certified pair into ``dob_params.yaml`` and every filter it
computed into ``design_record.json`` (per joint ``filters``: ``paper_eq25``, ``optimal_raw``,
``optimal``, ``binomial_spec``, ``binomial`` for the paper's spec). The figures of the paper
are made with the filters designed from the paper's own weights (``optimal_raw``: the
supremum of (15); ``binomial_spec``: ``wc = a_2/3``); this module deploys them as the profiles
``optimal`` and ``binomial`` of one file, written with the designer's own YAML writer.

Usage: ``python -m dob_tools.experiments.deploy RECORD OUT [--profile NAME=FILTER ...]``
"""

import json
import sys

from dob_common.spinning import ArgumentParser

from dob_tools.design.param_yaml import write_params_yaml

__all__ = ['PAPER_PAIR', 'deploy', 'main']

#: Profile -> filter key of the design record, for the paper's pair.
PAPER_PAIR = {'binomial': 'binomial_spec', 'optimal': 'optimal_raw'}


def deploy(record_path, out_path, profiles=None, active='optimal'):
    """Write ``out_path`` with ``profiles`` (profile -> record filter key) of every joint.

    Returns
    -------
    dict
        ``{profile: {joint: {'num', 'den', 'label'}}}`` as written.

    Raises
    ------
    ValueError
        If the record cannot be read or lacks a joint's filter (one line, names the key).
    """
    profiles = dict(profiles or PAPER_PAIR)
    from dob_common.files import InputFileError, read_regular
    try:
        record = json.loads(read_regular(record_path, 64 * 1024 * 1024))
    except InputFileError as err:
        raise ValueError(str(err)) from None
    except ValueError as err:
        raise ValueError(f'{record_path}: not JSON: {err}') from None
    joints_rec = record.get('joints') if isinstance(record, dict) else None
    if not isinstance(joints_rec, list) or not joints_rec:
        raise ValueError(f'{record_path}: no joints (not a design_record.json)')
    joints, out = [], {p: {} for p in profiles}
    for r in joints_rec:
        name = r.get('joint')
        try:
            joints.append({'name': name, 'kp': r['kp'], 'kd': r['kd'], 'J_n': r['J_n'],
                           'B_n': r['B_n']})
        except KeyError as err:
            raise ValueError(f'{record_path}: joint {name}: no {err.args[0]}') from None
        for prof, key in profiles.items():
            f = (r.get('filters') or {}).get(key)
            if not isinstance(f, dict) or 'num' not in f or 'den' not in f:
                raise ValueError(f'{record_path}: joint {name}: no filter {key!r} '
                                 f'(has {sorted(r.get("filters") or {})})')
            out[prof][name] = {'num': [float(v) for v in f['num']],
                               'den': [float(v) for v in f['den']], 'label': f.get('label')}
    yaml_profiles = {}
    for prof, per_joint in out.items():
        yaml_profiles[prof] = {j: {'num': v['num'], 'den': v['den']}
                               for j, v in per_joint.items()}
        yaml_profiles[prof]['description'] = (
            f'design_record {profiles[prof]}: '
            + '; '.join(f'{j} {v["label"]}' for j, v in per_joint.items()))
    write_params_yaml(out_path, joints, yaml_profiles,
                      active=active if active in yaml_profiles else next(iter(yaml_profiles)))
    return out


def main(argv=None):
    """Command line; returns the exit status (1 with one line on bad input)."""
    parser = ArgumentParser(prog='dob_tools.experiments.deploy',
                            description=__doc__.splitlines()[0])
    parser.add_argument('record', help='design_record.json of design_qfilter')
    parser.add_argument('out', help='parameter YAML to write')
    parser.add_argument('--profile', action='append', default=[], metavar='NAME=FILTER',
                        help='profile NAME from record filter FILTER (default: the paper pair '
                             + ', '.join(f'{k}={v}' for k, v in PAPER_PAIR.items()) + ')')
    args = parser.parse_args(argv)
    profiles = {}
    for item in args.profile:
        name, sep, key = item.partition('=')
        if not sep or not name or not key:
            print(f'deploy: error: --profile {item!r}: expected NAME=FILTER', file=sys.stderr)
            return 1
        profiles[name] = key
    try:
        written = deploy(args.record, args.out, profiles or None)
    except ValueError as err:
        print(f'deploy: error: {err}', file=sys.stderr)
        return 1
    for prof, per_joint in written.items():
        print(f'   {prof}: ' + '; '.join(f'{j} = {v["label"]}' for j, v in per_joint.items()))
    print(f'   wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
