#!/usr/bin/env python3
"""Rewrite the parameter tables of the package READMEs from the nodes' tables.

Each README holds its table between the markers of :func:`dob_common.params.readme_table`;
a test of each package fails when the README and the table differ. Run after editing a table:

    python scripts/update_param_tables.py          # rewrite
    python scripts/update_param_tables.py --check  # exit 1 (naming the README) if one differs

Needs the packages importable (``. scripts/env.sh`` after a build, or the source tree: the
script puts ``src/<pkg>`` on the path itself).
"""

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for _pkg in ('dob_common', 'dob_controller', 'flexible_arm_sim', 'dob_tools'):
    sys.path.insert(0, os.path.join(ROOT, 'src', _pkg))

from dob_common.params import readme_table, replace_readme_table  # noqa: E402


def tables():
    """Return ``[(readme path, key, markdown)]`` of every node table."""
    from dob_controller.params import schema_markdown
    from dob_tools.bag.recorder import SCHEMA as RECORDER
    from dob_common.params import markdown
    from flexible_arm_sim.params import node_schema_markdown
    from flexible_arm_sim.command_echo import SCHEMA as command_echo
    src = os.path.join(ROOT, 'src')
    return [(os.path.join(src, 'flexible_arm_sim', 'README.md'), 'flexible_arm_sim',
             node_schema_markdown()),
            (os.path.join(src, 'flexible_arm_sim', 'README.md'), 'command_echo',
             markdown(command_echo)),
            (os.path.join(src, 'dob_controller', 'README.md'), 'dob_controller',
             schema_markdown()),
            (os.path.join(src, 'dob_tools', 'README.md'), 'recorder_node', markdown(RECORDER))]


def main(argv=None):
    """Rewrite (or, with ``--check``, compare) every README table; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--check', action='store_true', help='compare only; exit 1 on a diff')
    args = parser.parse_args(argv)
    status = 0
    for path, key, table in tables():
        with open(path, encoding='utf-8') as f:
            text = f.read()
        try:
            new = replace_readme_table(text, key, table)
        except ValueError as err:
            print(f'{os.path.relpath(path, ROOT)}: {err}', file=sys.stderr)
            return 2
        if new == text:
            continue
        if args.check:
            print(f'{os.path.relpath(path, ROOT)}: table {key} differs from the code',
                  file=sys.stderr)
            status = 1
        else:
            with open(path, 'w', encoding='utf-8') as f:
                f.write(new)
            print(f'{os.path.relpath(path, ROOT)}: table {key} rewritten')
        assert args.check or readme_table(new, key) == table
    return status


if __name__ == '__main__':
    sys.exit(main())
