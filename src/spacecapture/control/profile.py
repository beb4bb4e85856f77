"""The capture profile: momentum management for wheels that cannot hold an oblique capture at once.

A target that arrives off the tool axis brings angular momentum ``L = m_t (r x v) + I_t w`` about the
base's centre of mass (``r``, ``v``, ``w``: its position, velocity and spin relative to the base, from the
navigation; its spin's share was left out before this round), which
only the wheels can remove, at ``tau_max`` at most (:mod:`spacecapture.feasibility`). The paper's
reference stops the target in a few seconds; the arm's reaction then asks the wheels for tens of N*m and
the target slides off the plate. When ``control.momentum_budget`` (``eta``) is > 0 and the wheels would
need longer than ``control.profile_engage`` to remove ``L`` at ``eta tau_max``, the impedance capture
replaces, from the first sensed contact (the spring-sensed force above ``control.contact_threshold``), the
reference and admittance of Eq. 15-25 by a profile of the target's deceleration over
``T = |L| / (eta tau_max)``, so that the arm and target swing about a still base while the wheels unload:

- across the face (no force is sensed there: friction carries it), the end-effector moves with the
  target's tangential velocity at contact, decreasing linearly to zero over ``T``;
- along the face's normal, a force law: the admittance holds the sensed push at
  ``P_d = m_t |v_n| / max(T - t, control.profile_end)`` (``v_n``: the measured approach speed), the push
  that stops the target at ``T``, and otherwise follows the target's measured normal velocity (Bc);
- the plate's angle: the admittance of Eq. 15 about the angle at contact.

``control.profile_handback`` after ``T``, or once the springs have not sensed ``control.contact_floor``
(default a tenth of ``control.contact_threshold``; allocated's design rule L) for ``control.profile_end``
(the target has left the plate: a swing planned for it would carry the arm on alone), the paper's
reference takes over again from the pose then. The normal push keeps the friction that the tangential
deceleration needs as long as the contact's friction exceeds the approach's slope (``friction_needed`` of
the feasibility). The compiled law does the same in ``impedance_capture.c`` (``profile``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..buffers import ProfileFields, ProfileStage
from .impedance import Admittance
from .reference import ReferenceTrajectory

__all__ = ["CaptureProfile"]

#: Stages (:class:`~spacecapture.buffers.ProfileStage`) as the state holds them: waiting for the first
#: contact, the profile driving the admittance, off (not needed, or handed back to the paper's reference).
WAITING, ENGAGED, OFF = (float(stage) for stage in ProfileStage)


class CaptureProfile(ProfileFields):
    """The capture profile's parameters and state (module docstring); ``step`` runs one control sample.
    Its fields (the target's mass and inertia as the controller knows them, the wheels' bound
    ``wheel_torque`` (< 0: unlimited, the profile then never needed), ``budget``, ``engage``, ``end``,
    ``handback``, ``threshold`` from ``control.momentum_budget``, ``profile_engage``, ``profile_end``,
    ``profile_handback``, ``contact_threshold``; its state) are declared in
    :class:`~spacecapture.buffers.ProfileFields`.
    """

    def _contact(self, pose: np.ndarray, target_pose: np.ndarray, twist: np.ndarray,
                 admittance: Admittance) -> None:  # fmt: skip
        """At the first sensed contact: engage when the wheels need longer than ``engage``."""
        v, r = twist[:2], target_pose[:2]
        momentum = self.target_mass * (r[0] * v[1] - r[1] * v[0]) + self.target_inertia * twist[2]
        unlimited = self.wheel_torque < 0
        self.duration = 0.0 if unlimited else abs(momentum) / (self.budget * self.wheel_torque)
        self.stage = ENGAGED if not unlimited and self.duration > self.engage else OFF
        self.contact_time = self.clock
        self.axis = np.array([math.cos(pose[2]), math.sin(pose[2])])
        self.tangential_speed = float(-v[0] * self.axis[1] + v[1] * self.axis[0])
        self.contact_pose = admittance.pose.copy()
        self.travel = 0.0

    def flown(self) -> dict[str, Any]:
        """What the run did with the profile: ``contact``, the time the springs first felt more than
        ``threshold`` (None: never, the plan was not flown); ``engaged``, whether the profile then drove the
        admittance (the wheels needed longer than ``engage``); ``time``, the T it flew [s]."""
        contact = self.stage != WAITING
        engaged = contact and self.wheel_torque >= 0 and self.duration > self.engage
        return {"contact": float(self.contact_time) if contact else None, "engaged": bool(engaged),
                "time": float(self.duration) if engaged else 0.0}  # fmt: skip

    def step(self, dt: float, pose: np.ndarray, wrench: np.ndarray, target_pose: np.ndarray,
             twist: np.ndarray, admittance: Admittance, reference: ReferenceTrajectory, *,
             sensed: np.ndarray | None = None) -> bool:  # fmt: skip
        """One sample; True when the profile drove the admittance (the reference is then its pose).
        ``twist``: the target's relative twist from the navigation, which plans at the first contact;
        ``sensed``: the one the force law follows after it (default the same; control.contact_twist: the
        plate's in contact)."""
        if self.budget <= 0:
            return False
        self.clock += dt
        felt = math.hypot(wrench[0], wrench[1])
        if self.stage == WAITING and felt > self.threshold:
            self._contact(pose, target_pose, twist, admittance)
        if self.stage != ENGAGED:
            return False
        if felt > self.floor:
            self.last_contact = self.clock
        elapsed = self.clock - self.contact_time
        # handed back after its time, or once the springs have not felt the target for profile_end: the
        # target has left the plate, and a swing planned for it would carry the arm on alone
        if elapsed > self.duration + self.handback or self.clock - self.last_contact > self.end:
            self.stage = OFF
            reference.reset(pose)
            return False
        self._drive(dt, elapsed, wrench, twist if sensed is None else sensed, admittance)
        reference.value = admittance.pose.copy()
        return True

    def _drive(self, dt: float, elapsed: float, wrench: np.ndarray, twist: np.ndarray,
               admittance: Admittance) -> None:  # fmt: skip
        """The admittance along the profile: the force law along the normal, the tangential speed's ramp
        across it, Eq. 15 about the contact angle."""
        ad, (n0, n1) = admittance, self.axis
        to_go = max(self.duration - elapsed, self.end)
        v_n = twist[0] * n0 + twist[1] * n1
        push = -(wrench[0] * n0 + wrench[1] * n1)
        wanted = self.target_mass * max(0.0, -v_n) / to_go
        rate_n, rate_t = ad.rate[0] * n0 + ad.rate[1] * n1, -ad.rate[0] * n1 + ad.rate[1] * n0
        acc_n = (-(push - wanted) - ad.b[0] * (rate_n - v_n)) / ad.m[0]
        speed = self.tangential_speed * max(0.0, 1.0 - elapsed / self.duration)
        self.travel += speed * dt
        across = -(ad.pose[0] - self.contact_pose[0]) * n1 + (ad.pose[1] - self.contact_pose[1]) * n0
        acc_t = (-ad.b[1] * (rate_t - speed) - ad.k[1] * (across - self.travel)) / ad.m[1]
        acc_phi = (wrench[2] - ad.b[2] * ad.rate[2] - ad.k[2] * (ad.pose[2] - self.contact_pose[2])) / ad.m[2]
        accel = np.array([acc_n * n0 - acc_t * n1, acc_n * n1 + acc_t * n0, acc_phi])
        ad.rate = ad.rate + accel * dt
        ad.pose = ad.pose + ad.rate * dt
