# dob_tools/design/__init__.py - offline Q-filter designer
"""Offline robust-optimal Q-filter designer after Yun & Su, IEEE TCST 22(2), 2014.

Modules: :mod:`.spec` (design spec), :mod:`.plant` (eq. (20), Delta), :mod:`.weights`
(W_U fit, E of (10), W_Q), :mod:`.binomial`, :mod:`.hinf_design` (method 1),
:mod:`.equaliser` (method 2), :mod:`.certificate`, :mod:`.param_yaml`, :mod:`.plots`,
:mod:`.pipeline`, :mod:`.cli` (``design_qfilter``).  No rclpy here.
"""

from dob_tools.design.binomial import binomial_q, max_binomial_cutoff
from dob_tools.design.equaliser import equaliser_design
from dob_tools.design.hinf_design import design_optimal
from dob_tools.design.spec import load_spec

__all__ = ['binomial_q', 'max_binomial_cutoff', 'design_optimal', 'equaliser_design',
           'load_spec']
