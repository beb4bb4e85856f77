"""The energy budget as a figure: every term over time, and the balance; a spatial run's accounting."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..energy import TERMS, EnergyBudget
from ..spatial_momentum import SpatialEnergy
from ._common import plt, save

__all__ = ["energy_figure", "spatial_energy_figure"]


def energy_figure(budget: EnergyBudget, path: Path, title: str = "") -> Path:
    """Stacked terms (they should fill a band of constant height: the initial energy) and the residual."""
    fig, (top, middle, bottom) = plt.subplots(3, 1, figsize=(8, 8), sharex=True, height_ratios=[3, 2, 1])
    values = np.array(list(budget.terms.values()))
    positive = np.clip(values, 0, None)
    negative = np.clip(values, None, 0)
    colors = plt.cm.tab10(np.arange(len(TERMS)))
    top.stackplot(budget.t, positive, labels=list(TERMS.values()), colors=colors, alpha=0.85)
    if (negative < 0).any():
        top.stackplot(budget.t, negative, colors=colors, alpha=0.85)
    top.plot(budget.t, budget.total, color="k", lw=1.2, label="sum of all terms")
    top.set_ylabel("energy [J]")
    top.set_title(title or "Energy budget: where the target's kinetic energy goes")
    top.legend(fontsize=7, loc="center right")
    top.grid(alpha=0.3)
    # the end-effector's share, too small to see in the stack: what the springs hold, and what they and the
    # contact have dissipated so far
    for i, key in enumerate(TERMS):
        if key in ("spring_axial", "spring_torsional", "dissipated_spring_damping", "dissipated_contact"):
            middle.plot(budget.t, 1e3 * budget.terms[key], color=colors[i], lw=1.2, label=TERMS[key])
    middle.set_ylabel("end-effector [mJ]")
    middle.legend(fontsize=7, loc="center right")
    middle.grid(alpha=0.3)
    scale = budget.terms["kinetic_target"][0]
    bottom.plot(budget.t, 100 * budget.residual / scale, color="C3", lw=1)
    bottom.set_ylabel("balance [% of KE₀]")
    bottom.set_xlabel("time [s]")
    note = f"max |residual| = {100 * budget.closure:.3f} % of the target's initial kinetic energy"
    bottom.text(0.99, 0.9, note, transform=bottom.transAxes, ha="right", va="top", fontsize=8)
    bottom.grid(alpha=0.3)
    return save(fig, path)


def spatial_energy_figure(energy: SpatialEnergy, path: Path, title: str = "") -> Path:
    """A spatial run's energy accounting over time (:class:`~spacecapture.spatial_momentum.SpatialEnergy`):
    the mechanical energy and, from the start, the work of the base's actuators and of the joints, the
    dampers' dissipation and the contact's work (the remainder: its curve is the balance, not a check of
    it); below, the end-effector's and the contact's share on their own scale."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, height_ratios=[3, 2])
    terms = (("mechanical energy", energy.mechanical, "k"), ("base's work", energy.base_work, "C0"),
             ("joints' work", energy.joint_work, "C1"),
             ("dampers' dissipation (-)", -energy.spring_damping, "C2"),
             ("contact's work", energy.contact, "C3"))  # fmt: skip
    for label, values, color in terms:
        top.plot(energy.t, values, lw=1.2, color=color, label=label)
    top.set_ylabel("energy [J]")
    top.set_title(title or "Energy accounting: where the target's kinetic energy goes")
    top.legend(fontsize=7, loc="center right")
    top.grid(alpha=0.3)
    for label, values, color in terms[3:]:
        bottom.plot(energy.t, 1e3 * values, lw=1.2, color=color, label=label)
    bottom.set_ylabel("end-effector, contact [mJ]")
    bottom.set_xlabel("time [s]")
    bottom.legend(fontsize=7, loc="center right")
    bottom.grid(alpha=0.3)
    return save(fig, path)
