# dob_tools/identify/deploy.py - the identified nominal model as a controller parameter file
"""Write the identified nominal model of a spec as a ``dob_controller`` parameter file.

``python -m dob_tools.identify.deploy SPEC OUT``: ``<joint>.nominal_inertia`` and
``<joint>.nominal_damping`` of every joint of the identified spec (``identify_joints``),
under ``/**``, to be layered over the controller's own file (``--params-file`` after it).
This is what ``scripts/run_data_driven_design.sh`` deploys when no filter certifies for the
measured family: the identified nominal model with the filters of the base file - labelled
so in the report, and *not* certified.
"""

import sys

from dob_common.files import load_yaml, write_atomic
import yaml

__all__ = ['main', 'nominal_params']


def nominal_params(spec):
    """Return the ``ros__parameters`` mapping of the nominal model of ``spec`` (a mapping)."""
    joints = spec.get('joints') if isinstance(spec, dict) else None
    if not isinstance(joints, dict) or not joints:
        raise ValueError('no joints in the spec')
    out = {}
    for name, js in joints.items():
        try:
            out[f'{name}.nominal_inertia'] = float(js['nominal']['J_n'])
            out[f'{name}.nominal_damping'] = float(js['nominal']['B_n'])
        except (KeyError, TypeError, ValueError):
            raise ValueError(f'joint {name}: no nominal J_n, B_n') from None
    return out


def main(argv=None):
    """Entry point; returns the exit status (1: unreadable or malformed spec)."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print('usage: python -m dob_tools.identify.deploy SPEC OUT', file=sys.stderr)
        return 2
    try:
        spec = load_yaml(argv[0])          # its refusals name the file
        try:
            params = nominal_params(spec)
        except ValueError as exc:
            raise ValueError(f'{argv[0]}: {exc}') from None
        write_atomic(argv[1], f'# Identified nominal model of {argv[0]} (not a certified '
                     'design: the filters are those of the file this one is layered over)\n'
                     + yaml.safe_dump({'/**': {'ros__parameters': params}}, sort_keys=False))
    except ValueError as exc:
        print(f'deploy: error: {exc}', file=sys.stderr)
        return 1
    except OSError as exc:
        print(f'deploy: error: {argv[1]}: cannot write: {exc.strerror or exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
