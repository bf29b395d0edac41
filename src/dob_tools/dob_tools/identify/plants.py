# dob_tools/identify/plants.py - plants of eq. (19) for the closed-loop harness and the truth
r"""Plants of eq. (19) (Yun & Su 2014) behind one small interface, for any joint count.

A plant has ``n_joints``, ``names``, ``equilibrium(q0) -> (tau0, x0)`` (motor torque and state
at rest at posture ``q0``), ``dynamics(x, tau) -> dx/dt`` (the reference right-hand side, used
for the linearisation) and ``step(x, tau, dt) -> x`` (the integrator the simulator uses), with
the state ``x = [q, qd, q_M, qd_M]`` (each ``n`` long).

- :class:`ArmPlant`: the paper's two-link arm of :mod:`dob_common.plant.model` with the
  simulator's own stepper :class:`dob_common.plant.integrators.ArmStepper`.
- :class:`PendulumJointPlant`: one flexible joint driving one link in gravity, the same
  equations with ``n = 1`` (``J qdd + B qd + m g l_c cos q = K_f (q_M - q)``,
  ``J_M qdd_M + B_M qd_M = tau - K_f (q_M - q)``), integrated by the simulator's generic RK4
  (:func:`dob_common.plant.integrators.rk4_step`). The dynamics model of the simulator is
  two-link only, so a one-joint identification runs on this plant.
"""

import math

from dob_common.plant import model
from dob_common.plant.integrators import ArmStepper, DEFAULT_SUBSTEPS, rk4_step
import numpy as np

__all__ = ['ArmPlant', 'PendulumJointPlant']


class ArmPlant:
    """The two-link arm of eq. (19) at a payload, stepped as the simulator steps it.

    Parameters
    ----------
    arm : dob_common.plant.model.ArmParams
        Arm (e.g. ``flexible_arm_sim.params.load_arm_params()``).
    payload : float >= 0, optional
        Tip payload [kg] (default the arm's).
    substeps : int
        RK4 substeps per period (the simulator's default).

    """

    def __init__(self, arm, payload=None, substeps=DEFAULT_SUBSTEPS):
        self.arm = arm if payload is None else model.with_payload(arm, payload)
        self.n_joints = self.arm.n_joints
        self.names = tuple(self.arm.joint_names) or tuple(
            f'joint{i + 1}' for i in range(self.n_joints))
        self._stepper = ArmStepper(self.arm, substeps)

    def equilibrium(self, q0):
        """Return ``(tau0, x0)`` holding the arm at rest at ``q0``."""
        return model.equilibrium_for_posture(self.arm, q0)

    def dynamics(self, x, tau):
        """Return ``dx/dt`` of eq. (19) (reference implementation)."""
        return model.dynamics(self.arm, x, tau)

    def step(self, x, tau, dt):
        """Advance one period with ``tau`` held (the simulator's integrator)."""
        return self._stepper.step(x, tau, dt)

    def link_inertia(self, q0):
        """Return the diagonal of ``J(q0)`` [kg m^2]."""
        return np.diag(model.inertia(self.arm, q0)).copy()

    def gravity_stiffness(self, q0):
        """Return the diagonal of ``dG/dq`` at ``q0`` [N m/rad]."""
        return np.diag(model.gravity_jacobian(self.arm, q0)).copy()

    @property
    def joints(self):
        """Return the per-joint :class:`dob_common.plant.model.JointParams`."""
        return self.arm.joints


class PendulumJointPlant:
    """One flexible joint of eq. (19) driving one link in gravity (``n = 1``).

    Parameters
    ----------
    joint : dob_common.plant.model.JointParams
        Shaft, friction and rotor (Table C-I).
    link_inertia : float > 0
        Link inertia about the joint axis ``J`` [kg m^2].
    mass_com : float >= 0
        ``m l_c`` [kg m] of the link (gravity torque ``m l_c g cos q``).
    g : float >= 0
        Gravity [m/s^2].
    substeps : int
        RK4 substeps per period.

    """

    def __init__(self, joint, link_inertia, mass_com, g=9.8, substeps=DEFAULT_SUBSTEPS,
                 name='joint1'):
        self.jp = joint
        self.J = float(link_inertia)
        self.mgl = float(mass_com) * float(g)
        self.n_joints = 1
        self.names = (name,)
        self.substeps = int(substeps)

    @property
    def joints(self):
        """Return the one joint's parameters as a tuple."""
        return (self.jp,)

    def equilibrium(self, q0):
        """Return ``(tau0, x0)`` at rest at ``q0``."""
        q = float(np.asarray(q0, dtype=float).reshape(-1)[0])
        shaft = self.mgl * math.cos(q)
        return np.array([shaft]), np.array([q, 0.0, q + shaft / self.jp.K_f, 0.0])

    def dynamics(self, x, tau):
        """Return ``dx/dt``."""
        q, qd, qm, qdm = x
        shaft = self.jp.K_f * (qm - q)
        return np.array([qd, (shaft - self.jp.B * qd - self.mgl * math.cos(q)) / self.J, qdm,
                         (float(tau[0]) - shaft - self.jp.B_M * qdm) / self.jp.J_M])

    def step(self, x, tau, dt):
        """Advance one period with ``tau`` held (generic RK4 of the simulator)."""
        return rk4_step(lambda s: self.dynamics(s, tau), x, dt, self.substeps)

    def link_inertia(self, q0):
        """Return ``[J]``."""
        return np.array([self.J])

    def gravity_stiffness(self, q0):
        """Return ``[d(m g l_c cos q)/dq] = [-m g l_c sin q0]``."""
        q = float(np.asarray(q0, dtype=float).reshape(-1)[0])
        return np.array([-self.mgl * math.sin(q)])
