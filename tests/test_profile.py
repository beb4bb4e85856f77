"""The capture profile (spacecapture.control.profile) on constructed cases with known answers: when it
engages, the time it plans, the ramp across the face and the force law along it, and the hand-back."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spacecapture.control.impedance import Admittance
from spacecapture.control.profile import ENGAGED, OFF, WAITING, CaptureProfile
from spacecapture.control.reference import ReferenceTrajectory

DT = 0.001


def _parts():
    admittance = Admittance((1.5, 1.5, 0.75), (100.0, 100.0, 50.0), (120.0, 120.0, 60.0))
    admittance.reset(np.array([3.0, 0.0, 0.0]))
    return admittance, ReferenceTrajectory(0.8, 0.1, 0.01)


def _contact(profile, twist, target=(3.5, 0.0, 0.0), push=10.0):
    admittance, reference = _parts()
    wrench = np.array([-push, 0.0, 0.0])  # the target pushes the plate back along its normal (+x)
    driven = profile.step(DT, np.zeros(3), wrench, np.array(target), np.array(twist), admittance, reference)
    return driven, admittance, reference


def test_it_plans_the_time_the_wheels_need_and_engages_only_past_engage():
    profile = CaptureProfile(100.0, 0.0, 1.0, 0.5, 3.0, 1.0, 0.5, 5.0, 0.5)
    driven, _, _ = _contact(profile, (-0.1, -0.02, 0.0))
    # L = m (x vy - y vx) = 100 * 3.5 * -0.02 = -7 N*m*s; T = 7 / (0.5 * 1) = 14 s
    assert driven and profile.stage == ENGAGED
    assert profile.duration == pytest.approx(14.0, rel=1e-12)
    assert profile.tangential_speed == pytest.approx(-0.02, rel=1e-12)
    head_on = CaptureProfile(100.0, 0.0, 1.0, 0.5, 3.0, 1.0, 0.5, 5.0, 0.5)
    assert not _contact(head_on, (-0.1, -0.001, 0.0))[0] and head_on.stage == OFF  # 0.7 s < 3 s
    unlimited = CaptureProfile(100.0, 0.0, -1.0, 0.5, 3.0, 1.0, 0.5, 5.0, 0.5)
    assert not _contact(unlimited, (-0.1, -0.02, 0.0))[0] and unlimited.stage == OFF


def test_the_plan_counts_the_targets_spin():
    spinning = CaptureProfile(100.0, 10.0, 1.0, 0.5, 3.0, 1.0, 0.5, 5.0, 0.5)
    _contact(spinning, (-0.1, -0.02, 0.3))
    # L = 100 * 3.5 * -0.02 + 10 * 0.3 = -4 N*m*s: the spin gives back 3 of the orbit's 7; T = 8 s
    assert spinning.duration == pytest.approx(8.0, rel=1e-12)


def test_nothing_happens_before_the_contact_or_without_a_budget():
    waiting = CaptureProfile(100.0, 0.0, 1.0, 0.5, 3.0, 1.0, 0.5, 5.0, 0.5)
    assert not _contact(waiting, (-0.1, -0.02, 0.0), push=4.9)[0] and waiting.stage == WAITING
    none = CaptureProfile(100.0, 0.0, 1.0, 0.0, 3.0, 1.0, 0.5, 5.0, 0.5)
    assert not _contact(none, (-0.1, -0.02, 0.0))[0] and none.stage == WAITING and none.clock == 0.0


def test_the_ramp_across_the_face_and_the_push_along_it():
    profile = CaptureProfile(100.0, 0.0, 1.0, 0.5, 3.0, 1.0, 0.5, 5.0, 0.5)
    _, admittance, reference = _contact(profile, (-0.1, -0.02, 0.0))
    T, twist = profile.duration, np.array([-0.1, -0.02, 0.0])
    wanted = 100.0 * 0.1 / T  # the push that stops 0.1 m/s in T with 100 kg
    wrench = np.array([-wanted, 0.0, 0.0])
    for _ in range(int(round(T / 2 / DT))):  # half-way: the ramp is at half the speed
        profile.step(DT, np.zeros(3), wrench, np.array([3.5, 0.0, 0.0]), twist, admittance, reference)
    assert admittance.rate[1] == pytest.approx(-0.01, abs=2e-4)  # across the face: half of -0.02
    # along the normal the force law: the plate follows the target's -0.1 m/s, faster towards it while the
    # push is below the one that stops it in the time to go, m |v_n| / (T - t), by the difference over Bc
    # (the admittance follows it with a lag of Mc / Bc = 15 ms)
    t = DT * round(T / 2 / DT) - 1.5 / 100.0
    expected = -0.1 + (100.0 * 0.1 / (T - t) - wanted) / 100.0
    assert admittance.rate[0] == pytest.approx(expected, abs=1e-5)  # the law off: 7e-3 away
    np.testing.assert_array_equal(reference.value, admittance.pose)


def test_it_hands_back_to_the_papers_reference_after_its_time():
    profile = CaptureProfile(100.0, 0.0, 1.0, 0.5, 3.0, 1.0, 0.5, 5.0, 0.5)
    _, admittance, reference = _contact(profile, (-0.1, -0.02, 0.0))
    steps = int(math.ceil((profile.duration + 0.5) / DT)) + 1
    pose = np.array([2.0, -0.1, 0.05])
    driven = [profile.step(DT, pose, np.zeros(3), np.zeros(3), np.zeros(3), admittance, reference)
              for _ in range(steps)]  # fmt: skip
    assert driven[0] and not driven[-1] and profile.stage == OFF
    np.testing.assert_array_equal(reference.value, pose)  # the paper's reference starts from the pose
