"""Docs that stay true: doctests run, file references resolve, no machine paths.

- Every ``>>>`` example in the Python packages under ``src/`` runs (doctest, one test per
  module; modules are found by scanning the sources, so a new doctest is picked up).
- Every Markdown file and every Python module that names a ``.md`` file, or a path under the
  repository's own folders (``src/``, ``scripts/``, ``test/``, ``benchmarks/``, ...), names one
  that exists (relative to the file, the repository or a package).
- No tracked doc or source names an absolute path of the machine it was written on.
"""

import doctest
import importlib
import os
import re
import subprocess

import pytest

pytestmark = pytest.mark.ros      # starts processes (git, bash, python)


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ('dob_common', 'dob_controller', 'dob_tools', 'flexible_arm_sim')


def _tracked(*patterns):
    out = subprocess.run(['git', 'ls-files', '--', *patterns], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout.split()
    return [p for p in out if os.path.isfile(os.path.join(ROOT, p))]


def _doctest_modules():
    mods = []
    for pkg in PACKAGES:
        base = os.path.join(ROOT, 'src', pkg)
        for path in _tracked(f'src/{pkg}/{pkg}/*.py'):
            with open(os.path.join(ROOT, path), encoding='utf-8') as f:
                if '>>> ' not in f.read():
                    continue
            rel = os.path.relpath(os.path.join(ROOT, path), base)
            mods.append(rel[:-3].replace(os.sep, '.').removesuffix('.__init__'))
    return sorted(mods)


DOCTEST_MODULES = _doctest_modules()


def test_doctests_are_found():
    assert 'dob_common.paper' in DOCTEST_MODULES and len(DOCTEST_MODULES) >= 10


@pytest.mark.parametrize('module', DOCTEST_MODULES)
def test_doctests(module):
    mod = importlib.import_module(module)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0
    assert result.failed == 0, f'{result.failed} doctest(s) of {module} failed (see output)'


#: Names of files the tools write (examples in the docs, not files of the repository).
GENERATED = {'report.md', 'data_driven_report.md'}
_REF = re.compile(r'(?<![\w<>{}*$./~-])((?:[\w.-]+/)*[\w-]+\.(?:md|py|yaml|sh|txt|cfg|ini))\b')
_ROOTS = ('src/', 'scripts/', 'test/', 'tests/', 'benchmarks/', 'requirements/', 'config/')
#: Absolute paths that belong to one machine (a normal ROS install's /opt/ros is fine).
_MACHINE = re.compile(r'(?<![\w.])/(?:work|home|root|tmp|mnt|Users)/[\w.-]')


def _resolves(tok, doc, tracked):
    here = os.path.dirname(doc)
    cands = [os.path.normpath(os.path.join(here, tok)), tok]
    cands += [f'src/{p}/{tok}' for p in PACKAGES] + [f'src/{p}/{p}/{tok}' for p in PACKAGES]
    return any(c in tracked or os.path.isdir(os.path.join(ROOT, c)) for c in cands)


def _broken_references(paths, tracked):
    bad = []
    for doc in paths:
        with open(os.path.join(ROOT, doc), encoding='utf-8') as f:
            for i, line in enumerate(f, 1):
                for m in _REF.finditer(line):
                    tok = m.group(1)
                    if os.path.basename(tok) in GENERATED:
                        continue
                    if (tok.endswith('.md') or tok.startswith(_ROOTS)) and not _resolves(
                            tok, doc, tracked):
                        bad.append(f'{doc}:{i}: {tok}')
    return bad


def test_doc_references_point_to_files_that_exist():
    tracked = set(_tracked())
    docs = [d for d in _tracked('*.md', '*.py', '*.sh', '*.yaml', '*.cfg')
            if d != 'test/test_docs.py']          # this file names missing files on purpose
    bad = _broken_references(docs, tracked)
    assert bad == [], 'references to files that do not exist:\n' + '\n'.join(bad)


def test_the_reference_check_sees_a_missing_file(tmp_path):
    doc = tmp_path / 'doc.md'
    doc.write_text('See README_core.md and `scripts/run_tests.sh`.\n')
    rel = os.path.relpath(doc, ROOT)
    assert _broken_references([rel], set(_tracked())) == [f'{rel}:1: README_core.md']


def test_no_doc_names_a_path_of_this_machine():
    bad = []
    for doc in _tracked('*.md', '*.py', '*.sh', '*.yaml', '*.cfg', '*.txt', '*.xml'):
        if doc.startswith('test/') or '/test/' in doc:
            continue            # tests use temporary directories by design
        with open(os.path.join(ROOT, doc), encoding='utf-8') as f:
            for i, line in enumerate(f, 1):
                if _MACHINE.search(line):
                    bad.append(f'{doc}:{i}: {line.strip()}')
    assert bad == [], 'absolute paths of a machine in docs:\n' + '\n'.join(bad)
