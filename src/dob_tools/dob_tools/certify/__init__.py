"""MIMO Nyquist and disk-margin certificate of a PD + DOB candidate (``certify``).

:mod:`.loop` (the discrete closed loop of the whole arm), :mod:`.disk` (multiloop disk
margin, D-scale bound of mu), :mod:`.inputs` (parameter file and workspace), :mod:`.model_form`
(the certificate over a workspace), :mod:`.plots`, :mod:`.cli`, :mod:`.search` (the certified
binomial filter and ``J_n`` with the best disturbance rejection).
"""
