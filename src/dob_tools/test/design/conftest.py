"""Test setup: make dob_tools and dob_controller importable from the source tree."""

import os
import sys

_SRC = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
for _pkg in ('dob_tools', 'dob_controller'):
    _path = os.path.join(_SRC, _pkg)
    if _path not in sys.path:
        sys.path.insert(0, _path)
