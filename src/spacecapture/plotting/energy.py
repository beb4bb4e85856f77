"""The energy budget as a figure: every term over time, and the balance."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..energy import TERMS, EnergyBudget
from ._common import plt, save

__all__ = ["energy_figure"]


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
