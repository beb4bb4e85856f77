"""A user's own arm (``chaser.arm``, issue 30 item 1): an MJCF or URDF file read through MuJoCo's loader
(``MjSpec.from_file``), checked and described for the spatial schema, and handed to the scene as a spec to
attach (:func:`arm_spec`; :mod:`spacecapture.plant.spatial_scene` attaches it with ``MjSpec.attach``).

The arm's chain is the path from the file's world body to the tool body (``chaser.arm_tool``): its hinge
joints, in the file's order from the root outward, are the chain's joints (``th1..thN``). A joint of
another kind on that path (slide, ball, free), a joint off it (a second branch, a finger), or a body with
two joints is refused in one line naming it: the law's coordinates are one hinge per joint of one chain.
The file's joint ranges (where it limits a joint) become the default of ``control.joint_angle_limits``
(Eq. 26, the law's limits: the engine's own stops are turned off so that the plant is the links chain's);
its actuators, sensors, keyframes and contacts are not used (the plant applies the law's joint torques;
only the plate-target pair collides).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["ArmDescription", "arm_path", "arm_spec", "read_arm"]


@dataclass(frozen=True)
class ArmDescription:
    """What the schema needs of an arm file: its hinge joints from the root to the tool body (the names in
    the file), each one's range [rad] where the file limits it (None where it does not), and whether its
    compiler reads angles in degrees (``<compiler angle="degree"/>``, MJCF's default: a value written
    into one of its joints, a ``ref``, is then read in degrees, attached or not)."""

    path: str
    tool: str
    joints: tuple[str, ...]
    ranges: tuple[tuple[float, float] | None, ...]
    degree: bool


def arm_path(value: Any) -> str:
    """The arm file's absolute path (a relative one from the working folder; a scenario file's own
    ``chaser.arm`` is anchored at its folder when the file is read)."""
    return str(Path(str(value)).expanduser().resolve())


def _load(path: str):
    """The file as an ``MjSpec``: ``ValueError`` with MuJoCo's own message in one line where it cannot."""
    import mujoco

    if not Path(path).is_file():
        raise ValueError(f"chaser.arm = {path!r}: no such file; give an MJCF or URDF file (relative to the "
                         "scenario file)")  # fmt: skip
    try:
        return mujoco.MjSpec.from_file(path)
    except (ValueError, RuntimeError) as exc:
        said = " ".join(str(exc).removeprefix("Error: ").split())
        raise ValueError(f"chaser.arm = {path!r}: MuJoCo cannot load it: {said}") from None


def _path_to(body) -> list:
    """The bodies from the world's child down to ``body`` (root first)."""
    chain = []
    while body.parent is not None:  # the world body has none
        chain.append(body)
        body = body.parent
    return chain[::-1]


def _chain_joints(spec, path: str, tool: str) -> list:
    """The joints from the root to ``tool``, each checked (one hinge per body, none off the path)."""
    import mujoco

    body = spec.body(tool) if tool else None
    if body is None:
        names = ", ".join(b.name for b in spec.bodies if b.name and b.name != "world")
        raise ValueError(f"chaser.arm_tool = {tool!r}: no body of that name in {path!r}; give one of its "
                         f"bodies ({names or 'it has none'})")  # fmt: skip
    on_path = _path_to(body)
    chain = [j for b in on_path for j in b.joints]
    for joint in spec.joints:
        if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            kind = mujoco.mjtJoint(joint.type).name.removeprefix("mjJNT_").lower()
            raise ValueError(f"chaser.arm: joint {joint.name!r} of {path!r} is a {kind} joint; the chain "
                             "takes hinge joints only")  # fmt: skip
        if all(joint is not j for j in chain):
            raise ValueError(f"chaser.arm: joint {joint.name!r} of {path!r} is not between the arm's root "
                             f"and its tool body {tool!r}; the chain is one path of hinges (fix or remove "
                             "it)")  # fmt: skip
    for b in on_path:
        if len(b.joints) > 1:
            raise ValueError(f"chaser.arm: body {b.name!r} of {path!r} has {len(b.joints)} joints; give each "
                             "hinge a body of its own")  # fmt: skip
    if not chain:
        raise ValueError(f"chaser.arm = {path!r}: no hinge joint between its root and the tool body "
                         f"{tool!r}; the chain needs at least one")  # fmt: skip
    return chain


@functools.lru_cache(maxsize=64)
def _described(path: str, tool: str, stamp: tuple[int, int]) -> ArmDescription:
    spec = _load(path)
    chain = _chain_joints(spec, path, tool)
    names = [joint.name for joint in chain]
    if any(not name for name in names):
        raise ValueError(f"chaser.arm: a hinge of {path!r} has no name; name every joint of the chain")
    model = spec.compile()  # the ranges in radians, as the file's compiler settings say
    ranges = []
    for name in names:
        joint = model.joint(name)
        limited = bool(model.jnt_limited[joint.id])
        ranges.append((float(joint.range[0]), float(joint.range[1])) if limited else None)
    return ArmDescription(path, tool, tuple(names), tuple(ranges), bool(spec.compiler.degree))


def read_arm(path: Any, tool: Any) -> ArmDescription:
    """The arm file at ``path`` described, its chain ending at the body ``tool``; ``ValueError`` in one
    line for a missing file, one MuJoCo cannot load (its message), a tool body not in it, a joint not a
    hinge or off the chain, or no hinge at all. Read once per file version (its size and time)."""
    where = arm_path(path)
    if not isinstance(tool, str) or not tool:
        raise ValueError(f"chaser.arm = {where!r} without chaser.arm_tool: name the body at whose frame the "
                         "end-effector is added")  # fmt: skip
    try:
        stat = Path(where).stat()
        stamp = (stat.st_size, stat.st_mtime_ns)
    except OSError:
        stamp = (-1, -1)
    return _described(where, tool, stamp)


def arm_spec(path: str):
    """The arm file as an ``MjSpec`` to attach: its actuators, sensors, keyframes, contact pairs and
    exclusions removed, every geom out of collisions, every joint's engine limit off (Eq. 26's limits are
    the law's, as for ``[[chaser.links]]``)."""
    import mujoco

    spec = _load(path)
    for kind in ("actuators", "sensors", "keys", "pairs", "excludes"):
        for element in list(getattr(spec, kind)):
            spec.delete(element)
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 0, 0
    for joint in spec.joints:
        joint.limited, joint.range = mujoco.mjtLimited.mjLIMITED_FALSE, [0.0, 0.0]
    return spec
