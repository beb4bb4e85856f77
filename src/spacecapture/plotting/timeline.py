"""When a capture's video shows what: slow through the impact, real time through the contact that follows,
faster after; the same timeline for MuJoCo's rendering and for the 2-D drawing."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Timeline", "story"]

#: The phases around the first contact at t_c: (start, end) relative to t_c [s] and the playback speed
#: (simulated seconds per second of video). Before and after them the video runs at the caller's ``speed``.
PHASES = ((-0.25, 1.0, 0.5), (1.0, 3.0, 1.0))


@dataclass(frozen=True)
class Timeline:
    """A video's frames: the log row each shows and the playback speed it is shown at.

    Attributes
    ----------
    rows : (frames,) int array
        Index into the result's time axis, non-decreasing.
    speeds : (frames,) float array
        Simulated seconds per second of video at each frame (1: real time, below 1: slow motion).
    contact : float or None
        The time of the first contact [s], None if the target never touched.
    """

    rows: np.ndarray
    speeds: np.ndarray
    contact: float | None


def _playback(tau: float, contact: float | None, speed: float) -> float:
    if contact is None:
        return speed
    for start, end, slow in PHASES:
        if contact + start <= tau < contact + end:
            return min(slow, speed)
    return speed


def story(t: np.ndarray, contact_force: np.ndarray, fps: int, speed: float) -> Timeline:
    """The frames of a run's video: ``speed`` times real time, except from 0.25 s before the first contact
    to 1 s after it (half real time: the impact) and from there to 3 s after it (real time: the contact);
    never faster than ``speed``.

    Parameters
    ----------
    t : (rows,) array [s]
        The result's time axis.
    contact_force : (rows,) array [N]
        The compressive contact force; its first positive sample is the first contact.
    fps : int
        Frames per second of the video.
    speed : float
        Simulated seconds per second of video outside the impact and the contact.
    """
    touched = np.flatnonzero(np.asarray(contact_force) > 0)
    contact = float(t[touched[0]]) if touched.size else None
    edges = sorted({contact + edge for phase in PHASES for edge in phase[:2]}) if contact is not None else []
    times, speeds, tau = [], [], float(t[0])
    while tau <= t[-1] + 1e-9:
        rate = _playback(tau, contact, speed)
        times.append(tau)
        speeds.append(rate)
        following = next((edge for edge in edges if edge > tau + 1e-12), np.inf)
        tau = min(tau + rate / fps, following)  # a fast frame never steps over the impact's start
    if times[-1] < t[-1] - 1e-9:  # the run's last state, under the verdict
        times.append(float(t[-1]))
        speeds.append(speeds[-1])
    rows = np.searchsorted(t, np.array(times) - 1e-9).clip(0, len(t) - 1)
    return Timeline(rows=rows, speeds=np.array(speeds), contact=contact)


def speed_label(speed: float) -> str:
    """How a playback speed reads on screen."""
    if speed == 1.0:
        return "real time (1x)"
    if speed < 1.0:
        return f"slow motion ({speed:g}x)"
    return f"{speed:g}x faster than real time"
