"""Design rules: the settings of ``allocated`` derived from the spacecraft a scenario declares.

A user describing only the spacecraft (masses and inertias, actuator limits, sensors, requirements, the
run's duration) leaves the ``[control]`` keys at their defaults; with ``control.design_rules`` on (the
default), ``allocated`` replaces each key still at its default by the value its rule gives, and keeps
every key the scenario sets to another value. Each rule is written from the physics of the capture, with
its constants fixed here before any campaign judged them (docs/paper-mapping.md, "Design rules"); none was
fitted to a campaign. The rules, per axis ``i`` of the base (x, y, attitude):

H. **The base's hold** (Eq. 9). The allocation realizes the PD's acceleration through the whole model, so
   an acceleration ``a_i`` costs ``M_i a_i`` of the actuator, ``M_i`` the diagonal of the locked chaser's
   base block ``H_bb(q0)`` (its mass for x and y, its inertia about the base's centre of mass for the
   attitude). With ``u_i`` the actuator's bound on that axis (``F_max / sqrt 2`` per axis of the force's
   circle, ``tau_max``) and ``e_i`` requirement (c)'s threshold on it (``b / sqrt 2`` per axis, ``theta_b``):
   - authority: the whole bound at half the threshold, ``w_i^2 = 2 u_i / (M_i e_i)``, the other half
     left for the overshoot; ``kd_i = 2 w_i`` (critically damped) and ``kp_i = w_i^2``, each capped below;
   - navigation: the base pose's error (``s_i``, its white, Gauss-Markov and bias sigmas added in
     quadrature) asks at most a tenth of the bound, ``M_i kp_i s_i <= u_i / 10``, and its twist's error
     through the damping the same, ``M_i kd_i s'_i <= u_i / 10``;
   - correlation: where the base pose's error is Gauss-Markov with time ``tau``, the loop's slow pole
     ``kp_i / kd_i`` at most half its rate, ``kp_i <= kd_i / (2 tau)`` (``kd_i`` the one flown: the
     scenario's where it sets ``control.base_kd``): a filter cannot remove an error
     correlated over seconds, and a hold that follows it moves the base, and the captured target with it
     relative to the plate; slower than the error, the hold averages it (the rate, accurate, still damps);
   - the tap (D, 2026-12-22): on the position axes, the slow pole ``p = kp_i / kd_i`` at most the largest
     whose following of the base position's error moves the base (and the plate against the resting
     target) at three sigmas below the touch speed ``v_t = F_d / (c + sqrt(k m_p))``, the speed at which
     the plate and slider (``m_p``, beyond the axial spring) tapping the target through the contact
     (stiffness ``k``, damping ``c``) reach requirement (d)'s force ``F_d``; the speed's variance through
     ``p / (s + p)`` is ``p^2 (s_m^2 / (1 + p tau) + s_w^2 + s_b^2) + s_rw^2 p / 2`` (:func:`drift_pole`).
     At the realistic scenario's 5 mm over 10 s and the paper's contact, ``v_t`` = 0.10 mm/s and kp on x
     and y falls from 0.145 to 0.021 1/s^2 (chosen on the fifth grid's seen cases, three draws of their
     navigation; on the sixth grid, fixed before it was run, it neither helped nor hurt the captures and
     held the base closer: docs/results.md).
   Without a bound on an axis the paper's gains stand for the authority and the navigation's tenth
   (nothing limits them: the ideal ceiling's), and the correlation's pole still slows them: a hold that
   follows a correlated error moves the base whatever its actuators (without it, allocated on unlimited
   actuators under examples/realistic-scenario.toml's navigation met all five in none of the fifth grid's
   504 scenarios: the base followed its 5 mm, 10 s position error, the target 8.5-72 mm/s off it). In 3-D
   the spatial ``allocated`` takes the same arithmetic (:func:`hold_gains`) on the base's six axes
   (:func:`spatial_hold`: the box's bound on each axis, ``b / sqrt 3`` and ``theta_b / sqrt 3`` per axis);
   the spatial law's other strategies keep the paper's gains.
J. **The joints' estimator**: encoders with any error get a first-order filter at a fifth of the joint
   loop's bandwidth, ``T_j = 1 / (5 sqrt(joint_kp))`` (11 deg of phase at the loop's crossover).
V. **The target's relative twist**: with any error on it, a first-order filter at the admittance's own
   natural frequency, ``T_v = sqrt(Mc / Kc)`` along the tool axis (Eq. 15): the admittance cannot follow
   faster motion, so the filter takes the noise without slowing what it can follow; at least two of the
   navigation's update periods, so that its held steps are smoothed.
B. **The base's navigation in the arm**: with any error on the base's pose, the arm's kinematics at the
   pose the PD holds (``held_base_kinematics``), so that the base's navigation reaches the base PD alone.
S. **The springs after contact**: with any error, rate or latency on the target's twist, the capture
   profile's force law follows the plate's twist while the spring-sensed force says the plate touches
   the target (``contact_twist``; above rule L's ``contact_floor``, not the first impact's threshold):
   the paper's own sensing, which sees the target's normal motion through the contact far better than a
   camera does (the reference of Eq. 25 keeps the navigation's: fed the plate's own velocity it would push
   the plate on).
P. **The capture plan** (``momentum_budget`` and the plan recorded in the run's metadata): the wheels'
   torque is shared by the hold's corrections (a quarter kept back), a margin for the navigation's share
   (a tenth) and the capture profile: ``eta = 0.65``. The plan's time is ``T = |L| / (eta tau_max)`` with
   ``L`` the angular momentum the target brings about the base's centre of mass, its spin included
   (``m_t r x v + I_t w``, from the first measurement). The plan is checked against the run: the contact
   (``t_c``: the gap over the approach speed) plus ``T`` plus the profile's handback plus requirement
   (e)'s stable time must end within the duration (else ``eta`` is raised up to the 0.75 the hold leaves,
   and the plan said impossible beyond); the arm's path (:func:`follows`): the face carried with the
   target while it is decelerated, by its relative velocity times ``T / 2``, its angle held and the
   base still, reached by the arm's inverse kinematics within Eq. 26's angle limits and at the joint
   rates the decelerating speed asks within its rate limit (else ``eta`` is raised, up to the same
   0.75, for a shorter plan and its shorter travel; beyond that the plan takes more of the wheels'
   torque, up to all of it, for a path the arm can follow, and is said infeasible: the hold's share is
   spent, but a folded arm at its limits loses the target and can throw it, where a base that turns a
   little more keeps it; with the share of the path the arm follows and the joint that stops it where
   even the whole torque is not enough); the contact's friction at least ``tan`` of
   the approach's angle (a uniform deceleration across the face needs it). A plan that fails a check is
   not flown (``plan.flown`` false, ``momentum_budget`` 0): the paper's reference captures instead, and
   the plan says why (``plan.feasible`` false with its reason). A profile flown where its own checks fail
   is the fold-and-throw divergence: the profile's force law holds a small push the arm cannot follow
   to the end, the target re-impacts at 20-40 N and the arm, folded at its limits, throws it; the paper's
   reference never diverged on the fourth grid (0 of its 504 scenarios with ``momentum_budget = 0``,
   measured after that grid's verdict: there the plan's infeasible 50 of the ceiling's captures met all
   five 3 times either way, and 16 of its 27 divergences were among them). A budget the scenario sets
   is flown as set.
L. **The contact's floor** (``contact_floor``): the profile's force law holds the push
   ``P_d = m_t v_n / T`` (the uniform deceleration that stops the approach speed ``v_n`` in ``T``), below
   a newton for a long plan (115 kg at 0.15 m/s over 20 s: 0.86 N), so a fixed tenth of the first
   impact's ``contact_threshold`` (0.5 N) reads a held target as gone, hands the capture back to the
   paper's reference (which stops the target along the normal in seconds and leaves its motion across
   the face), and keeps rule S's plate twist off. The floor is the midpoint between no contact and the
   held push, ``P_d / 2`` (equal margins both ways), no lower than three times the spring sensors' 1-sigma
   force error (``sqrt((s_as s_x)^2 + (s_ad s_x')^2)``, the axial spring's stiffness and damping times
   the sensed offset's and rate's errors) and no higher than today's tenth of the threshold; a plan with
   no profile keeps the tenth.
F. **The first contact** (``contact_threshold``, 2026-12-22): the profile is flown from the first
   spring-sensed force above it. The plate and slider (``m_p``, beyond the axial spring) struck by a far
   heavier target take its normal speed ``v_n`` and load the axial spring (``s_as``) to about
   ``v_n sqrt(s_as m_p)`` at their axial mode (the sixth grid's runs: 0.96-1.17 times it from 0.056 to
   0.227 m/s), under the paper's 5 N below 0.106 m/s, where the profile then never engaged and a target
   sliding across the face kept its slide. The threshold is half that force (the first measurement's
   ``v_n``), at most the paper's 5 N, at least six sigmas of the springs' force error; rule L's tenth is
   taken of it. Found on the sixth grid's misses (seen, after its verdict; a fixed 2 N gained there and
   not on the fifth grid); on the seventh grid, fixed before it was run, 227 of the ceiling's 430 against
   219 without it (23 gained, 15 lost: within one draw's noise).
E. **Eq. 25's threshold above the navigation's error** (``eps``): the reference of Eq. 23 leads the
   end-effector by ``G`` along the target's measured relative velocity while its speed is at least
   ``eps`` (the paper's 1 cm/s). After the capture the true relative speed is nearly zero and the measured
   one is the navigation's error: where that error's 1-sigma is a few mm/s and correlated over seconds,
   the speed crosses 1 cm/s again and again, the reference leads the plate along the error and the
   plate bumps the stopped target away (requirement (a), and (d) and (e) with it). The threshold is three
   times the error's 1-sigma after rule V's filter (``T_v``), the larger of the linear axes' (in m/s) and
   the spin's (in rad/s; Eq. 25's one threshold serves both): a Gauss-Markov error with time ``tau``
   through the filter, ``s_m sqrt(tau / (tau + T_v))``; white noise held for the field's update period
   ``P``, ``s_w sqrt(P / (2 T_v + P))``; the bias; the random walk at the end of the run,
   ``s_rw sqrt(duration)``, in quadrature; and no lower than the paper's threshold. The approach speeds
   (5-25 cm/s) stay far above it, so the approach and the impact keep the paper's reference.

In 3-D the spatial ``allocated`` takes rules J, V, B, S and E with the planar arithmetic, one home
(:func:`estimator_rules`, :func:`speed_threshold`), on the spatial fields (:func:`spatial_estimator`): V's
filter on the relative twist's six components, E's threshold the largest of their six errors, S (no capture
profile in 3-D) on Eq. 25's reference along the contact normal alone (the plate's velocity along the tool
axis in contact); rules P and L stay planar.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from ..buffers import CONTACT_LEFT
from ..interface import Measurement
from ..model import ChainModel, controller_model
from ..scenario import Scenario
from ..scenario.schema import Control
from ..scenario.spatial import SpatialScenario

__all__ = [
    "Design",
    "Plan",
    "design",
    "designed_scenario",
    "estimator_rules",
    "follows",
    "hold_gains",
    "spatial_estimator",
    "spatial_hold",
    "speed_threshold",
]

#: Rule P: the share of the wheels kept for the hold's corrections; rules H and P: the share the
#: navigation's error may ask.
HOLD_SHARE, NOISE_SHARE = 0.25, 0.10
#: Rule E: how many of the navigation's sigmas Eq. 25's threshold clears.
CLEARED_SIGMAS = 3.0
#: Rule P: the wheels' share the profile plans with, and the most it may take.
PLAN_BUDGET, MOST_BUDGET = 1.0 - HOLD_SHARE - NOISE_SHARE, 1.0 - HOLD_SHARE
#: The control keys' defaults, for the ones that do not depend on the chaser (rule F's 5 N bound, and
#: whether a scenario left ``contact_threshold`` to the rules).
DEFAULTS = Control()


@dataclass(frozen=True)
class Plan:
    """The capture plan of rule P: its time, whether it meets the checks, and why not."""

    momentum: float  # |L| the wheels remove [N*m*s]
    budget: float  # eta
    time: float  # T [s]; 0 when the profile is not needed
    contact_time: float  # t_c [s]
    feasible: bool
    reason: str
    #: False where the plan fails a check and the rules chose the paper's reference instead (rule P)
    flown: bool = True


@dataclass(frozen=True)
class Design:
    """The derived settings (control keys and values) and the plan; ``rules``: the rule behind each key."""

    settings: dict[str, Any]
    plan: Plan
    rules: dict[str, str] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        settings = {k: list(v) if isinstance(v, tuple) else v for k, v in self.settings.items()}
        return {"settings": settings, "rules": self.rules, "plan": asdict(self.plan)}


def _sigma(sensing: Any, name: str, models: tuple[str, ...] = ("white", "markov", "bias"),
           size: int | None = None) -> np.ndarray:  # fmt: skip
    """The 1-sigma error of a Measurement field per component, its models added in quadrature; ``size``
    the components (default the planar field's: 3 for the base's and the target's, 2 for the springs')."""
    size = size or (3 if name.startswith(("base", "target")) else 2)
    table = getattr(sensing, name)
    total = np.zeros(size)
    for model in models:
        sigma = sensing.white(name) if model == "white" else getattr(table, model)
        total += np.broadcast_to(np.asarray(sigma, dtype=float), (size,)) ** 2
    return np.sqrt(total)


#: A hold's acceleration gains (kp, kd), one per axis each.
Gains = tuple[tuple[float, ...], tuple[float, ...]]


def _beyond_spring(scenario: Scenario | SpatialScenario) -> float:
    """The mass beyond the end-effector's axial spring, the plate's and the slider's [kg] (rules D and F)."""
    ee = scenario.chaser.end_effector
    return float(ee.plate.mass + ee.slider.mass)


def touch_speed(scenario: Scenario | SpatialScenario) -> float:
    """Rule D's touch speed [m/s]: the relative speed at which the plate, tapping the resting target, reaches
    requirement (d)'s force through the contact: the plate and slider (the mass beyond the axial spring,
    ``m_p``) on the contact's stiffness and damping, whose force peaks below ``v (c + sqrt(k m_p))``."""
    contact = scenario.contact
    root = math.sqrt(contact.stiffness * _beyond_spring(scenario))
    return scenario.requirements.contact_force / (contact.damping + root)


def drift_pole(sensing: Any, axis: int, size: int, touch: float) -> float:
    """Rule D: the largest slow pole ``p = kp / kd`` of the hold on position ``axis`` whose following of the
    base position's error moves the base at three sigmas below ``touch`` [1/s] (inf: no cap). The slow pole
    low-passes the error ``e`` (``x = p / (s + p) e``); the base's speed then has the variance
    ``p^2 (s_m^2 / (1 + p tau) + s_w^2 + s_b^2) + s_rw^2 p / 2`` (a Gauss-Markov error of sigma ``s_m`` and
    time ``tau``; white, bias: at most ``p`` times their sigma; a random walk of ``s_rw`` per sqrt s), which
    grows with ``p``: solved by bisection."""
    table = sensing.base_pose

    def sigma(model: str) -> float:
        return float(_sigma(sensing, "base_pose", (model,), size)[axis])

    markov, tau = sigma("markov"), table.markov_time
    level = sigma("white") ** 2 + sigma("bias") ** 2
    walk = sigma("random_walk") ** 2
    if not math.isfinite(touch) or (markov == 0 and level == 0 and walk == 0):
        return math.inf

    def speed(p: float) -> float:
        return CLEARED_SIGMAS * math.sqrt(p * p * (markov**2 / (1 + p * tau) + level) + walk * p / 2)

    lo, hi = 0.0, 1.0
    while speed(hi) < touch and hi < 1e6:
        hi *= 2
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if speed(mid) < touch else (lo, mid)
    return lo


def hold_gains(bound: np.ndarray, threshold: np.ndarray, mass: np.ndarray, sensing: Any, size: int,
               paper: tuple[np.ndarray, np.ndarray], flown_kd: Any = None,
               touch: float = math.inf) -> Gains:  # fmt: skip
    """Rule H's arithmetic per axis (module docstring), the plane's and space's one home: the base's
    acceleration gains ``(kp, kd)`` of Eq. 9 from each axis's bound ``u_i`` (inf: unlimited), requirement
    (c)'s threshold ``e_i`` and ``M_i`` (arrays of ``size``), and ``sensing``'s ``base_pose`` and
    ``base_twist`` errors on those ``size`` components: the authority, the navigation's tenth, the
    correlation's slow pole. On an unlimited axis the ``paper``'s gains ``(kp, kd)`` stand for the first
    two (nothing limits them) and the correlation's pole still slows them: it is not the actuators'.
    ``flown_kd``: the damping the law flies where it is not the rule's (a scenario's own
    ``control.base_kd``), which the pole then takes."""
    pose, twist = _sigma(sensing, "base_pose", size=size), _sigma(sensing, "base_twist", size=size)
    free = ~np.isfinite(bound)
    with np.errstate(divide="ignore", invalid="ignore"):
        authority = 2 * bound / (mass * threshold)  # w^2: the whole bound at half the threshold
        kd = np.minimum(
            2 * np.sqrt(authority), np.where(twist > 0, NOISE_SHARE * bound / (mass * twist), np.inf)
        )
        kp = np.minimum(authority, np.where(pose > 0, NOISE_SHARE * bound / (mass * pose), np.inf))
        kp, kd = np.where(free, paper[0], kp), np.where(free, paper[1], kd)
        damping = kd if flown_kd is None else np.asarray(flown_kd, dtype=float)
        correlated = np.broadcast_to(np.asarray(sensing.base_pose.markov, dtype=float), (size,)) > 0
        kp = np.where(correlated, np.minimum(kp, damping / (2 * sensing.base_pose.markov_time)), kp)
        moves = 2 if size == 3 else 3  # the position axes: x, y in the plane, x, y, z in 3-D
        poles = np.array([drift_pole(sensing, i, size, touch) if i < moves else np.inf for i in range(size)])
        kp = np.minimum(kp, damping * poles)  # rule D: the base's drift below the touch speed
    return tuple(float(x) for x in kp), tuple(float(x) for x in kd)


def _not_the_papers(gains: Gains, paper: tuple[np.ndarray, np.ndarray]) -> Gains | None:
    """Rule H's gains, or None where they are the paper's on every axis (every axis unlimited and no
    correlated error: the ideal ceiling's hold)."""
    same = all(np.array_equal(np.asarray(g), p) for g, p in zip(gains, paper, strict=True))
    return None if same else gains


def _unlimited(value: Any, size: int) -> np.ndarray:
    """An actuator's bound on ``size`` axes (None: unlimited, inf on each)."""
    return np.full(size, np.inf) if value is None else np.broadcast_to(np.asarray(value, float), (size,))


def _hold(scenario: Scenario, H: np.ndarray, flown_kd: Any = None) -> Gains | None:
    """Rule H: the base gains (acceleration gains), the paper's where an axis is unlimited (but for the
    correlation's pole, on ``flown_kd`` where the scenario sets the damping); None where they are the
    paper's on every axis."""
    act, req, control = scenario.chaser.actuators, scenario.requirements, scenario.control
    force = _unlimited(None if act.base_force is None else act.base_force / math.sqrt(2), 2)
    bound = np.concatenate([force, _unlimited(act.base_torque, 1)])
    threshold = np.array([req.base_position / math.sqrt(2)] * 2 + [req.base_attitude])
    paper = (np.asarray(control.base_kp, float), np.asarray(control.base_kd, float))
    gains = hold_gains(bound, threshold, np.diag(H)[:3], scenario.sensing, 3, paper, flown_kd,
                       touch_speed(scenario))  # fmt: skip
    return _not_the_papers(gains, paper)


def spatial_hold(scenario: SpatialScenario, H: np.ndarray,
                 paper: tuple[np.ndarray, np.ndarray]) -> Gains | None:  # fmt: skip
    """Rule H in 3-D, for the spatial ``allocated``: the base's six acceleration gains ``[x, y, z, about x,
    about y, about z]`` (:func:`hold_gains`), the ``paper``'s (the spatial law's own, six each) on an
    unlimited axis but for the correlation's pole; None where they are the paper's on every axis.

    ``H`` is the spatial chaser's mass matrix at the first state (MuJoCo's coordinates), its base block's
    diagonal ``M_i``: the chaser's mass along each axis, its inertia about each of the base's axes. ``u_i``
    is the box's own bound on each axis (each axis has thrusters and wheels of its own, not a share of a
    circle); the PD's position axes are the world's, the box's the base's, which the hold keeps within
    theta_b of its first attitude. Requirement (c) bounds the displacement's norm by ``b`` and the rotation's
    angle (the rotation vector's norm) by ``theta_b``: a sphere each, so each axis gets the half-side of the
    sphere's inscribed cube, ``b / sqrt 3`` and ``theta_b / sqrt 3``: an error within it on every axis
    keeps the norm within the sphere whatever the axes' errors' directions (the plane's ``b / sqrt 2`` is
    the inscribed square). The sigmas are ``[sensing]``'s spatial fields', the base pose's six components
    (position, then attitude) and its twist's."""
    act, req = scenario.chaser.actuators, scenario.requirements
    bound = np.concatenate([_unlimited(act.force_limits, 3), _unlimited(act.torque_limits, 3)])
    threshold = np.array([req.base_position / math.sqrt(3)] * 3 + [req.base_attitude / math.sqrt(3)] * 3)
    touch = touch_speed(scenario)
    gains = hold_gains(bound, threshold, np.diag(H)[:6], scenario.sensing, 6, paper, touch=touch)
    return _not_the_papers(gains, paper)


def spatial_estimator(scenario: SpatialScenario, control: Control) -> dict[str, Any]:
    """Rules J, V, B, S and E in 3-D, for the spatial ``allocated``: the planar arithmetic
    (:func:`estimator_rules`, :func:`speed_threshold`) on ``[sensing]``'s spatial fields (the joints' N
    components, the base pose's six, the target twist's six), with the spatial law's ``control`` (the
    paper's: the planar ``[control]`` defaults). ``joint_filter`` (J: ``1 / (5 sqrt(joint_kp))``),
    ``relative_twist_filter`` (V: ``sqrt(Mc / Kc)``, Eq. 15, the same along and about every axis in 3-D; at
    least two of the target twist's update periods) on the relative twist's six components,
    ``held_base_kinematics`` (B), ``contact_twist`` (S: the spatial law applies it along the contact normal,
    :meth:`~.spatial.SpatialEstimator.in_contact`) and ``eps`` (E: Eq. 25's threshold at three sigmas of
    the filtered error, the largest of the six components', the velocity's in m/s and the angular
    velocity's in rad/s, as the plane's one threshold serves both; at least the paper's)."""
    n = scenario.chaser.n_links
    sizes = {"joint_angles": n, "joint_rates": n, "base_pose": 6, "target_twist": 6}
    rules = estimator_rules(control, scenario.sensing, sizes)
    twist_filter = rules["relative_twist_filter"]
    rules["eps"] = speed_threshold(scenario.sensing, scenario.simulation, control.eps, twist_filter, size=6)
    return rules


#: Rule P's path check: the steps along the plan's path, the Newton iterations a step, the pose error a
#: step must reach [m, rad].
PATH_STEPS, PATH_ITERATIONS, PATH_TOLERANCE = 40, 30, 1e-6


def follows(scenario: Scenario, dyn: ChainModel, q: np.ndarray, travel: np.ndarray,
            speed: float) -> tuple[float, str]:  # fmt: skip
    """Rule P's reach: the share of the plan's path the arm can follow, and what stops it.

    The profile moves the face with the target, decelerated uniformly: from its pose at ``q`` by
    ``travel`` (the relative velocity times ``T / 2``), its angle held, the base still, at the speed
    ``speed sqrt(1 - s)`` a fraction ``s`` along. The arm follows a point if the inverse kinematics,
    continued from the previous point (damped Newton on the arm's joints, the fixed-base Jacobian),
    reaches it within Eq. 26's angle limits, and the joint rates that give the face that speed there
    (``J^+ v``) are within Eq. 26's rate limit."""
    from .joints import damped_inverse

    ctrl, joints = scenario.control, dyn.layout.joints
    limits = np.array(ctrl.joint_angle_limits or [(-np.inf, np.inf)] * len(scenario.chaser.links))
    lo, hi = limits[:, 0], limits[:, 1]  # resolved on load: the paper's, or the scenario's
    q, start = np.array(q, dtype=float), dyn.ee_pose(q)
    direction = travel / max(float(np.hypot(*travel)), 1e-12)
    for k in range(1, PATH_STEPS + 1):
        s = k / PATH_STEPS
        goal = start + np.array([travel[0] * s, travel[1] * s, 0.0])
        for _ in range(PATH_ITERATIONS):
            error = goal - dyn.ee_pose(q)
            if np.abs(error).max() < PATH_TOLERANCE:
                break
            q[joints] += damped_inverse(dyn.ee_jacobian(q)[:, joints], error)
        else:
            return (k - 1) / PATH_STEPS, f"no arm pose reaches {s:.0%} of the path"
        angles = q[joints]
        if (angles < lo).any() or (angles > hi).any():
            i = int(np.argmax(np.maximum(lo - angles, angles - hi)))
            return (k - 1) / PATH_STEPS, f"joint {i + 1} beyond its angle limit at {s:.0%} of the path"
        face = np.array([*(direction * speed * math.sqrt(max(1.0 - s, 0.0))), 0.0])
        rates = damped_inverse(dyn.ee_jacobian(q)[:, joints], face)
        if np.abs(rates).max() > ctrl.joint_rate_limit:
            i = int(np.argmax(np.abs(rates)))
            return (k - 1) / PATH_STEPS, f"joint {i + 1} beyond its rate limit at {s:.0%} of the path"
    return 1.0, "the arm follows the whole path"


def _plan(scenario: Scenario, first: Measurement, dyn: ChainModel, budget: float,
          adjustable: bool) -> Plan:  # fmt: skip
    """Rule P: the capture plan from the first measurement (``budget`` raised to fit the run where
    ``adjustable``)."""
    torque = scenario.chaser.actuators.base_torque
    r, v = first.target_pose[:2], first.target_twist[:2]
    spin = first.target_twist[2]
    momentum = float(abs(scenario.target.mass * (r[0] * v[1] - r[1] * v[0]) + scenario.target.inertia * spin))
    ee = dyn.ee_pose(first.q)
    normal = np.array([math.cos(ee[2]), math.sin(ee[2])])
    v_n = max(float(-(v @ normal)), 1e-9)  # the approach speed toward the face
    contact = scenario.initial.target.gap / v_n
    if torque is None:
        return Plan(momentum, budget, 0.0, contact, True, "unlimited wheels: no profile needed")
    sim, req = scenario.simulation, scenario.requirements
    if budget <= 0:  # control.momentum_budget = 0: no profile; the wheels still remove |L| at most at all
        return _no_profile(momentum, contact, torque, sim.duration - contact - req.stable_time)
    room = sim.duration - contact - scenario.control.profile_handback - req.stable_time
    needed = momentum / (torque * room) if room > 0 else math.inf
    eta = min(max(budget, needed), MOST_BUDGET) if adjustable else budget
    T = momentum / (eta * torque)
    reasons = []
    if needed > eta:
        reasons.append(f"the wheels need {T:.3g} s at {eta:.2f} of {torque:.3g} N*m for {momentum:.3g} "
                       f"N*m*s; the run leaves {max(room, 0):.3g} s")  # fmt: skip
    speed = float(np.hypot(*v))
    followed, why = follows(scenario, dyn, first.q, v * T / 2, speed)
    # a shorter plan, its travel with it: within the wheels' share the hold leaves, then with the hold's
    # share too for a path the arm can follow (said infeasible)
    for ceiling in (MOST_BUDGET, 1.0):
        if followed >= 1.0 or not adjustable or eta >= ceiling:
            continue
        eta = min(eta / max(followed, 1.0 / PATH_STEPS), ceiling)
        T = momentum / (eta * torque)
        followed, why = follows(scenario, dyn, first.q, v * T / 2, speed)
        if ceiling > MOST_BUDGET:
            reasons.append(f"the arm follows the path only at {eta:.2f} of the wheels, beyond the "
                           f"{MOST_BUDGET:.2f} the hold leaves: the base held with what is left")  # fmt: skip
    if followed < 1.0:
        reasons.append(
            f"the arm follows {followed * speed * T / 2:.3g} m of the {speed * T / 2:.3g} m the "
            f"target travels while decelerated at {eta:.2f} of the wheels ({why})"
        )
    v_t = float(abs(v[0] * normal[1] - v[1] * normal[0]))
    if scenario.contact.friction < v_t / v_n:
        reasons.append(f"friction {scenario.contact.friction:.3g} below the approach's slope {v_t / v_n:.3g}")
    return Plan(momentum, eta, T, contact, not reasons, "; ".join(reasons) or "the checks hold")


def _no_profile(momentum: float, contact: float, torque: float, room: float) -> Plan:
    """The plan of a scenario that sets ``control.momentum_budget = 0``: no profile (the paper's reference
    throughout); impossible only where even the wheels' whole torque cannot remove |L| before requirement
    (e)'s stable time must begin."""
    least = momentum / torque
    reason = "no profile (control.momentum_budget = 0): the paper's reference throughout"
    if least <= room:
        return Plan(momentum, 0.0, 0.0, contact, True, reason)
    short = (f"; the wheels need at least {least:.3g} s at their whole {torque:.3g} N*m for {momentum:.3g} "
             f"N*m*s; the run leaves {max(room, 0):.3g} s")  # fmt: skip
    return Plan(momentum, 0.0, 0.0, contact, False, reason + short)


#: The rule behind each derived key (module docstring).
RULES = {
    "base_kp": "H: the whole bound at half of (c) (unlimited: the paper's), the navigation's error a tenth, "
    "slower than its drift; D: its drift under the tap's speed",
    "base_kd": "H: critically damped at the authority (unlimited: the paper's), the navigation's rate "
    "error a tenth",
    "joint_filter": "J: a fifth of the joint loop's bandwidth, where the encoders have errors",
    "relative_twist_filter": "V: the admittance's natural period, at least two navigation updates",
    "held_base_kinematics": "B: where the base's navigation has errors",
    "contact_twist": "S: in contact, the target's twist from the springs, where the navigation's has errors",
    "momentum_budget": "P: the wheels' share left by the hold and the navigation, raised to fit the run",
    "contact_floor": "L: half the push the plan holds, above the spring sensors' 3 sigma, at most the tenth",
    "contact_threshold": "F: half the first impact's force on the axial spring, v_n sqrt(s_as m_p), at most "
    "the paper's 5 N, above the springs' 6 sigma",
    "eps": "E: Eq. 25's threshold at 3 sigma of the navigation's speed error after the filter, at least the "
    "paper's",
}


def _estimator(scenario: Scenario) -> dict[str, Any]:
    """Rules J, V, B and S for the planar scenario (:func:`estimator_rules`)."""
    return estimator_rules(scenario.control, scenario.sensing)


def estimator_rules(ctrl: Control, sensing: Any, sizes: dict[str, int] | None = None) -> dict[str, Any]:
    """Rules J, V, B and S, the plane's and space's one home: the joints' and the relative twist's filter
    times, whether the arm's kinematics take the held base, and whether the target's twist comes from the
    springs in contact, from ``sensing``'s errors; ``sizes``: the fields' components where they are not the
    planar ones (:func:`_sigma`)."""
    size = (sizes or {}).get
    encoders = any(
        _sigma(sensing, f, ("white", "markov"), size(f)).any() for f in ("joint_angles", "joint_rates")
    )
    twist = _sigma(sensing, "target_twist", ("white", "markov"), size("target_twist")).any()
    rate = sensing.target_twist.rate
    mass, stiffness = ctrl.impedance_mass[0], ctrl.impedance_stiffness[0]
    natural = math.sqrt(mass / stiffness) if stiffness > 0 else 0.0
    any_twist = _sigma(sensing, "target_twist", size=size("target_twist")).any()
    return {
        "joint_filter": 1.0 / (5.0 * math.sqrt(ctrl.joint_kp)) if encoders and ctrl.joint_kp > 0 else 0.0,
        "relative_twist_filter": max(natural, 2.0 / rate if rate > 0 else 0.0) if twist else 0.0,
        "held_base_kinematics": bool(_sigma(sensing, "base_pose", size=size("base_pose")).any()),
        "contact_twist": bool(any_twist or sensing.target_twist.timed),
    }


def _threshold(scenario: Scenario, twist_filter: float) -> float:
    """Rule E for the planar scenario (:func:`speed_threshold`)."""
    return speed_threshold(scenario.sensing, scenario.simulation, scenario.control.eps, twist_filter)


def speed_threshold(
    sensing: Any, simulation: Any, eps: float, twist_filter: float, size: int | None = None
) -> float:
    """Rule E: Eq. 25's speed threshold, above the navigation's error on the target's relative twist after
    the filter of time ``twist_filter`` (module docstring), at least ``eps`` (the paper's); the plane's and
    space's one home, the largest of the twist's ``size`` components (default the planar 3) [m/s, rad/s]."""
    table = sensing.target_twist
    period = 1.0 / table.rate if table.rate > 0 else simulation.control_period
    tau, T_v = table.markov_time, twist_filter

    def sigma(model: str) -> np.ndarray:
        return _sigma(sensing, "target_twist", (model,), size)

    variance = (sigma("white") ** 2 * period / (2 * T_v + period) + sigma("markov") ** 2 * tau / (tau + T_v)
                + sigma("bias") ** 2 + sigma("random_walk") ** 2 * simulation.duration)  # fmt: skip
    error = np.sqrt(variance)
    return float(max(eps, CLEARED_SIGMAS * max(error)))


def _approach(first: Measurement, dyn: ChainModel) -> float:
    """The target's measured normal speed toward the contact face at the first measurement [m/s]."""
    ee = dyn.ee_pose(first.q)
    return max(float(-(first.target_twist[:2] @ np.array([math.cos(ee[2]), math.sin(ee[2])]))), 0.0)


def _spring_noise(scenario: Scenario) -> float:
    """The spring sensors' 1-sigma error on the axial force [N]: stiffness and damping times the sensed
    offset's and rate's errors."""
    spring, sensing = scenario.chaser.end_effector.axial_spring, scenario.sensing
    return math.hypot(spring.stiffness * _sigma(sensing, "spring_offsets")[0],
                      spring.damping * _sigma(sensing, "spring_rates")[0])  # fmt: skip


def first_contact(scenario: Scenario, first: Measurement, dyn: ChainModel) -> float:
    """Rule F: the spring-sensed force that marks the first contact [N] (module docstring)."""
    stiffness = scenario.chaser.end_effector.axial_spring.stiffness
    impact = _approach(first, dyn) * math.sqrt(stiffness * _beyond_spring(scenario))
    floor = 2 * CLEARED_SIGMAS * _spring_noise(scenario)  # six sigmas of the springs' force error
    return float(min(DEFAULTS.contact_threshold, max(impact / 2, floor)))


def _floor(scenario: Scenario, first: Measurement, plan: Plan, dyn: ChainModel, threshold: float) -> float:
    """Rule L: the spring-sensed force above which the plate still touches the held target [N], at most a
    tenth of the first contact's ``threshold``."""
    tenth = CONTACT_LEFT * threshold
    if plan.time <= 0:
        return tenth
    push = scenario.target.mass * _approach(first, dyn) / plan.time  # P_d: the uniform deceleration over T
    return float(min(tenth, max(push / 2, CLEARED_SIGMAS * _spring_noise(scenario))))


def design(scenario: Scenario, first: Measurement, dyn: ChainModel | None = None, *,
           flown_kd: Any = None) -> Design:  # fmt: skip
    """The settings of the design rules for ``scenario`` (module docstring), from the first measurement
    (``dyn``: the controller's model of the chaser, built here if not given; ``flown_kd``: the base's
    damping the scenario sets, which rule H's correlation pole then takes)."""
    dyn = dyn or controller_model(scenario)
    settings: dict[str, Any] = {}
    gains = _hold(scenario, dyn.mass_matrix(first.q), flown_kd)
    if gains is not None:
        settings["base_kp"], settings["base_kd"] = gains
    settings.update(_estimator(scenario))
    given_filter = scenario.control.relative_twist_filter
    settings["eps"] = _threshold(scenario, settings["relative_twist_filter"] if given_filter is None
                                 else given_filter)  # fmt: skip
    given = scenario.control.momentum_budget  # a budget the scenario sets is the plan's (rule P checks it)
    plan = _plan(scenario, first, dyn, PLAN_BUDGET if given is None else given, adjustable=given is None)
    if given is None and not plan.feasible:  # rule P: a plan that fails its checks is not flown
        plan = replace(plan, flown=False, reason=f"{plan.reason}; not flown: the paper's reference instead")
    limited = scenario.chaser.actuators.base_torque is not None
    settings["momentum_budget"] = plan.budget if limited and plan.flown else 0.0
    settings["contact_threshold"] = first_contact(scenario, first, dyn)
    kept = not _unset(scenario.control, "contact_threshold", DEFAULTS)  # a set threshold is the one flown
    threshold = scenario.control.contact_threshold if kept else settings["contact_threshold"]
    settings["contact_floor"] = _floor(scenario, first, plan, dyn, threshold)
    return Design(settings, plan, {key: RULES[key] for key in settings})


def _unset(control: Control, key: str, paper: Control) -> bool:
    """Whether ``key`` was left to the rules: unset, or for the base gains (resolved on load) the paper's."""
    if key in ("base_kp", "base_kd", "eps", "contact_threshold"):  # resolved on load, or a default value
        return bool(getattr(control, key) == getattr(paper, key))
    return getattr(control, key) is None


def designed_scenario(scenario: Scenario, first: Measurement,
                      dyn: ChainModel | None = None) -> tuple[Scenario, Design | None]:  # fmt: skip
    """``scenario`` with the control keys still at their defaults replaced by the design rules' values
    (none when ``control.design_rules`` is off), and the design. The keys the rules derive are unset by
    default; the base gains, resolved on load, read as unset when they are the paper's through the chaser
    the controller believes in (with an error in the base's believed mass, the paper's gains read as set)."""
    if not scenario.control.design_rules:
        return scenario, None
    from ..scenario import scenario_from_dict

    paper = scenario_from_dict({"chaser": scenario.chaser.model_dump()}).control  # the defaults, this chaser
    kept_kd = None if _unset(scenario.control, "base_kd", paper) else scenario.control.base_kd
    result = design(scenario, first, dyn, flown_kd=kept_kd)
    update = {k: v for k, v in result.settings.items() if _unset(scenario.control, k, paper)}
    control = scenario.control.model_copy(update=update)
    return scenario.model_copy(update={"control": control}), Design(update, result.plan, {
        k: result.rules[k] for k in update})  # fmt: skip
