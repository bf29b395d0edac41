# dob_tools/certify/designer.py - the model certificate of design_qfilter's profiles
"""The model certificate (:mod:`.model_form`) of the profiles ``design_qfilter`` designs.

``design_qfilter --certify [WORKSPACE.yaml]`` certifies each profile (``optimal``,
``binomial``) of its records before anything is written: the gains, nominal model and filter
of every joint as they go to the parameter file, on the arm (default the paper arm) over the
workspace (default :data:`.inputs.DEFAULT_WORKSPACE`), at 1 kHz with a one-sample delay.
"""

from dob_tools.certify.inputs import CertifyInputError, default_workspace_path, load_workspace
from dob_tools.certify.loop import Controller
from dob_tools.certify.model_form import certify_model, DEFAULT_MIN_ALPHA, worst_index

__all__ = ['certify_records', 'worst_line']


def certify_records(records, workspace=None, arm_path=None, min_alpha=DEFAULT_MIN_ALPHA,
                    dt=1e-3, delay_samples=1, profiles=('optimal', 'binomial')):
    """Return ``{profile: certify result}`` of the designer's ``records``.

    Raises
    ------
    CertifyInputError
        Unreadable arm or workspace, joints other than the arm's.

    """
    from flexible_arm_sim.params import load_arm_params
    try:
        arm = load_arm_params(arm_path)
    except ValueError as err:
        raise CertifyInputError(str(err)) from None
    joints = tuple(r['joint'] for r in records)
    names = tuple(arm.joint_names) or tuple(f'joint{i + 1}' for i in range(arm.n_joints))
    if joints != names:
        raise CertifyInputError(f'the spec designs joints {list(joints)}, the arm has '
                                f'{list(names)} (--arm)')
    path = workspace or str(default_workspace_path())
    conditions, _ = load_workspace(path, len(joints))
    out = {}
    for prof in profiles:
        ctrl = Controller(joints, tuple(float(r['kp']) for r in records),
                          tuple(float(r['kd']) for r in records),
                          tuple(float(r['J_n']) for r in records),
                          tuple(float(r['B_n']) for r in records),
                          tuple((tuple(r['filters'][prof]['num']),
                                 tuple(r['filters'][prof]['den'])) for r in records),
                          dt, delay_samples)
        out[prof] = certify_model(ctrl, arm, conditions, min_alpha)
        out[prof]['workspace'] = path
    return out


def worst_line(result):
    """Return one line naming the worst condition of a result."""
    r = result['conditions'][worst_index(result['conditions'])]
    qs = ', '.join(f'{k} = {r[k]:.4g}' for k in sorted(r) if k[:1] == 'q' and k[1:].isdigit())
    return (f"payload {r['payload']:g} kg, {qs}: {r['unstable_poles']} unstable poles, "
            f"alpha = {r['alpha']:.3g}")
