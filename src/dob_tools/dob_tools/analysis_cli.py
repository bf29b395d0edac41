# dob_tools/analysis_cli.py - console script `analyse_experiments` (ROS-free).
"""Analyse recorded DOB experiments and write the paper comparison report.

Usage: ``analyse_experiments <bags_dir> [--out REPORT_DIR]``
"""

import argparse
import sys

from dob_tools.analysis import analyse, format_table, write_report

__all__ = ['main']


def main(argv=None):
    """Analyse ``<bags_dir>``, print the comparison table and write the report.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments without the program name (``sys.argv[1:]`` if None).

    Returns
    -------
    int
        0 on success.
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('bags_dir', help='directory of the sidecars <name>.json and bags <name>/')
    parser.add_argument('--out', default=None,
                        help='report directory (default: <bags_dir>/report)')
    args = parser.parse_args(argv)
    out = args.out or f'{args.bags_dir.rstrip("/")}/report'
    results = analyse(args.bags_dir)
    print(format_table(results))
    for exp in results['experiments']:
        if 'error' in exp:
            print(f'{exp["name"]}: {exp["error"]}', file=sys.stderr)
    for name, b in results['linear_bound'].items():
        print(f'{name}: 1/Kp = {b.get("pd_static", float("nan")):.3g} rad, linear peak '
              f'binomial {b.get("binomial", {}).get("peak", float("nan")):.3g} rad, optimal '
              f'{b.get("optimal", {}).get("peak", float("nan")):.3g} rad')
    for path in write_report(results, out):
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
