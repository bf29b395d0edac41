"""Linter: docstrings (pep257, numpydoc-friendly: D213, D413 ignored)."""

from ament_pep257.main import main
import pytest


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=['.', 'test', '--add-ignore', 'D213,D413'])
    assert rc == 0, 'Found code style errors / warnings'
