# dob_tools/analysis/cli.py - console script `analyse_experiments` (ROS-free).
"""Analyse recorded DOB experiments and write the paper comparison report.

Usage: ``analyse_experiments <bags_dir> [--out REPORT_DIR] [--certificate CERT.json ...]``

``--certificate``: a ``certify --json`` record of a deployed parameter file; the report gets a
section with its verdict and per-condition table (it does not change the exit status).

Exit status: 0 when every run was analysed; 1 when a run failed or its metrics were refused,
or a comparison group was refused (two runs of one filter in it; the report is still written
and names it); 2 on bad input (no such directory, no experiment,
a malformed sidecar: one line naming the file and the key).
"""

import glob
import os
import sys

from dob_common.files import check_output_dir, InputFileError
from dob_common.spinning import ArgumentParser

from dob_tools.analysis import analyse, AnalysisError, format_table, write_report
from dob_tools.analysis.certificates import read_certificate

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
        0 on success, 1 if a run has an error or a comparison group was refused, 2 on bad
        input.
    """
    parser = ArgumentParser(prog='analyse_experiments',
                            description=__doc__.splitlines()[0])
    parser.add_argument('bags_dir', help='directory of the sidecars <name>.json and bags <name>/')
    parser.add_argument('--out', default=None,
                        help='report directory (default: <bags_dir>/report)')
    parser.add_argument('--certificate', action='append', default=[], metavar='CERT.json',
                        help='certify --json record of a deployed parameter file: its verdict '
                             'and table go into the report (repeatable)')
    args = parser.parse_args(argv)
    try:
        certificates = [read_certificate(p) for p in args.certificate]
    except ValueError as exc:
        print(f'analyse_experiments: error: --certificate {exc}', file=sys.stderr)
        return 2
    out = args.out or f'{args.bags_dir.rstrip("/")}/report'
    if os.path.isdir(out) and (os.path.lexists(os.path.join(out, 'metadata.yaml'))
                               or glob.glob(os.path.join(out, '*.mcap'))):
        print(f'analyse_experiments: error: --out {out}: is a bag directory; the report is '
              'not written into a recording (give another --out)', file=sys.stderr)
        return 2
    try:
        if os.path.isdir(args.bags_dir):      # (else analyse says what it is)
            check_output_dir(out)             # before the analysis, not after it
        results = analyse(args.bags_dir)
    except (AnalysisError, InputFileError) as exc:
        print(f'analyse_experiments: error: {exc}', file=sys.stderr)
        return 2
    results['certificates'] = certificates
    print(format_table(results))
    errors = [e for e in results['experiments'].values() if 'error' in e]
    for name, b in results['linear_bound'].items():
        print(f'{name}: 1/Kp = {b.get("pd_static", float("nan")):.3g} rad, linear peak '
              f'binomial {b.get("binomial", {}).get("peak", float("nan")):.3g} rad, optimal '
              f'{b.get("optimal", {}).get("peak", float("nan")):.3g} rad')
    try:
        paths = write_report(results, out)
    except OSError as exc:
        print(f'analyse_experiments: error: cannot write the report to '
              f'{exc.filename or out}: {exc.strerror or exc}', file=sys.stderr)
        return 2
    for path in paths:
        print(f'wrote {path}')
    for exp in errors:
        print(f'analyse_experiments: {exp["name"]}: {exp["error"]}', file=sys.stderr)
    for line in results.get('refused') or []:
        print(f'analyse_experiments: {line}', file=sys.stderr)
    return 1 if errors or results.get('refused') else 0


if __name__ == '__main__':
    sys.exit(main())
