"""Tests of dob_common.qfilter: validation, realisation and Tustin discretisation."""

import numpy as np
import pytest

from dob_common import paper
from dob_common.qfilter import (discretise, filter_structure, frequency_response_error,
                                observer_ss, QFilter, validate_qfilter)


def binomial_312(wc):
    return QFilter(*paper.binomial_filter(3, 1, 2, wc), name=f'binomial wc={wc:g}')


Q_OPT1, Q_OPT2 = (QFilter(*paper.Q_OPT[j], name=f'Q_opt{i + 1}')
                  for i, j in enumerate(paper.JOINTS))
ALL_FILTERS = [Q_OPT1, Q_OPT2] + [binomial_312(paper.BINOMIAL_CUTOFF[j])
                                  for j in paper.JOINTS]
NOMINAL = [(200.0, 80.0), (130.0, 80.0)]   # Table C-I: J_n, B_n = B + B_M


def _resp(A, B, C, D, lam):
    return np.array([(C @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B) + D)[0]
                     for z in np.atleast_1d(lam)])


class TestQFilter:

    @pytest.mark.parametrize('q', ALL_FILTERS, ids=lambda q: q.name)
    def test_paper_and_binomial_filters_have_class_312(self, q):
        assert q.structure == (3, 1, 2)

    def test_qopt1_matches_eq25(self):
        # Yun & Su eq. (25), coefficients copied from the paper.
        assert Q_OPT1.num == (8.2, 28.8476, 48.2734)
        assert Q_OPT1.den == (1.0, 8.2, 28.8476, 48.2734)

    def test_binomial_is_one_minus_s3_over_s_plus_wc_cubed(self):
        wc = 8.2 / 3.0
        q = binomial_312(wc)
        s = 1j * np.logspace(-2, 2, 30)
        np.testing.assert_allclose(q(s), 1.0 - s ** 3 / (s + wc) ** 3, rtol=1e-12)

    def test_is_frozen_and_hashable(self):
        with pytest.raises(Exception):
            Q_OPT1.num = (1.0,)
        assert hash(Q_OPT1) == hash(QFilter(list(Q_OPT1.num), list(Q_OPT1.den)))

    @pytest.mark.parametrize('num, den, words', [
        ([1.0], [1.0, -1.0], 'unstable'),                       # pole at s = +1
        ([1.0, 2.0, 1.0], [1.0, 2.0, 1.0], 'improper'),          # k = 0 (biproper)
        ([1.0, 2.0, 3.0, 1.0], [1.0, 2.0, 1.0], 'improper'),     # k = -1
        ([float('nan'), 1.0], [1.0, 1.0, 1.0], 'finite'),
        ([1.0], [1.0, float('inf')], 'finite'),
        ([2.0], [1.0, 1.0], 'DC gain'),                         # Q(0) = 2
        ([], [1.0, 1.0], 'non-empty'),
        ([1.0], [0.0, 0.0], 'zero'),
        ([1.0], [1.0, 0.0], 's = 0'),
    ])
    def test_validate_rejects_with_reason(self, num, den, words):
        reasons = validate_qfilter(num, den)
        assert any(words in r for r in reasons), reasons
        with pytest.raises(ValueError, match=words):
            QFilter(num, den)

    def test_all_reasons_reported_together(self):
        msg = '; '.join(validate_qfilter([1.0, 1.0], [1.0, -1.0]))
        assert 'improper' in msg and 'unstable' in msg and 'DC gain' in msg

    def test_structure_internal_model_order(self):
        assert filter_structure([1.0], [1.0, 3.0, 3.0, 1.0]) == (3, 3, 0)
        assert filter_structure([1.0, 2.0], [1.0, 3.0, 3.0, 1.0])[2] == -1


class TestObserverSS:

    @pytest.mark.parametrize('q', ALL_FILTERS, ids=lambda q: q.name)
    @pytest.mark.parametrize('balance', [True, False])
    def test_realises_q_tau_minus_q_pn_inverse_omega(self, q, balance):
        j_n, b_n = 200.0, 80.0
        w = np.logspace(-2, 3, 50)
        H = _resp(*observer_ss(q, None, j_n, b_n, balance=balance), 1j * w)
        np.testing.assert_allclose(H[:, 1], q(1j * w), rtol=1e-9)
        np.testing.assert_allclose(H[:, 0], -q(1j * w) * (j_n * 1j * w + b_n), rtol=1e-9)

    def test_balanced_gramians_equal_and_diagonal(self):
        import scipy.linalg
        A, B, C, _ = observer_ss(Q_OPT1, None, 200.0, 80.0)
        Wc = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
        Wo = scipy.linalg.solve_continuous_lyapunov(A.T, -C.T @ C)
        np.testing.assert_allclose(Wc, Wo, atol=1e-8 * np.abs(Wc).max())
        np.testing.assert_allclose(Wc, np.diag(np.diag(Wc)), atol=1e-8 * np.abs(Wc).max())


class TestDiscretise:

    @pytest.mark.parametrize('q, nominal', list(zip(ALL_FILTERS, NOMINAL * 2)),
                             ids=[q.name for q in ALL_FILTERS])
    @pytest.mark.parametrize('dt', [1e-3, 5e-4, 1e-2])
    def test_tustin_within_1_percent_up_to_tenth_of_nyquist(self, q, nominal, dt):
        # Claim (c): worst relative error of both channels < 1 % for w <= 0.1 pi/dt.
        assert frequency_response_error(q.num, q.den, dt, *nominal, fraction=0.1) < 0.01

    def test_zoh_is_much_worse_than_tustin(self):
        e_t = frequency_response_error(Q_OPT1.num, Q_OPT1.den, 1e-3, 200.0, 80.0)
        e_z = frequency_response_error(Q_OPT1.num, Q_OPT1.den, 1e-3, 200.0, 80.0,
                                       method='zoh')
        assert e_z > 10.0 * e_t

    @pytest.mark.parametrize('dt', [1e-4, 1e-3, 0.1, 1.0])
    def test_tustin_keeps_dc_gains_and_stability(self, dt):
        A, B, C, D = discretise(Q_OPT2.num, Q_OPT2.den, dt, 130.0, 80.0)
        assert np.max(np.abs(np.linalg.eigvals(A))) < 1.0
        dc = _resp(A, B, C, D, 1.0)[0]
        np.testing.assert_allclose(dc, [-80.0, 1.0], rtol=1e-9)   # -B_n Q(0), Q(0)

    def test_tustin_keeps_internal_model_triple_zero_at_z_1(self):
        # 1 - Q has q + 1 = 3 zeros at s = 0 -> 3 zeros at z = 1: |1 - Q_d(1 + h)| ~ h^3.
        A, B, C, D = discretise(Q_OPT1.num, Q_OPT1.den, 1e-3, 200.0, 80.0)
        g = [abs(1.0 - _resp(A, B, C, D, 1.0 + h)[0, 1]) for h in (1e-5, 2e-5)]
        assert g[1] / g[0] == pytest.approx(8.0, rel=0.02)

    def test_rejects_bad_arguments(self):
        with pytest.raises(ValueError, match='dt'):
            discretise(Q_OPT1.num, Q_OPT1.den, 0.0, 1.0, 0.0)
        with pytest.raises(ValueError, match='method'):
            discretise(Q_OPT1.num, Q_OPT1.den, 1e-3, 1.0, 0.0, method='euler')
        with pytest.raises(ValueError, match='unstable'):
            discretise([1.0], [1.0, -1.0], 1e-3, 1.0, 0.0)
