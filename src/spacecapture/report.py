"""Self-contained HTML reports: one file, figures and animation embedded, nothing fetched from elsewhere."""

from __future__ import annotations

import base64
import html
import math
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .energy import EnergyBudget
from .requirements import REQUIREMENTS, Evaluation
from .scenario import Scenario, scenario_to_toml
from .scenario.schema import data_digest
from .scenario.spatial import SpatialScenario
from .writing import write_file

__all__ = ["capture_report", "tune_report", "validation_report"]

_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2em auto; max-width: 1100px;
       color: #222; line-height: 1.4; padding: 0 1em; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { margin-top: 1.6em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.7em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
th { background: #f3f3f3; }
.pass { color: #137333; font-weight: 600; } .fail { color: #b3261e; font-weight: 600; }
.meta { color: #555; font-size: 0.9em; } figure { margin: 1em 0; } img { max-width: 100%; }
figcaption { color: #555; font-size: 0.85em; } pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto;
       font-size: 0.8em; max-height: 30em; }
.grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(480px, 1fr)); gap: 0.5em 1.5em; }
.wide { overflow-x: auto; } .rate { white-space: nowrap; } .ci { display: block; white-space: nowrap; }
"""


def is_papers_scenario(scenario: Scenario | SpatialScenario) -> bool:
    """Whether ``scenario`` is the paper's (Section 4.3), its numerical settings (``[simulation]``: steps,
    integrator, duration) aside: only then is the paper's column beside ours."""
    if not isinstance(scenario, Scenario):  # a spatial scenario: the paper's capture is planar
        return False
    skip = {"simulation"}
    return scenario.model_dump(exclude=skip) == Scenario().model_dump(exclude=skip)


def requirement_rows(evaluations: dict[str, Evaluation]) -> list[dict]:
    """The requirements of one or more runs, ready to show (terminal or HTML): name, label (the name with
    its unit), bound ("<=" or ">="), threshold (with and without its unit), per run (value with and without
    its unit, passed), and the paper's value."""
    first = next(iter(evaluations.values()))
    rows = []
    for req in REQUIREMENTS:
        checks = [e.requirements[req.key] for e in evaluations.values()]
        threshold = first.requirements[req.key].threshold
        rows.append({
            "name": req.name,
            "label": req.label,
            "bound": req.bound,
            "threshold": req.display(threshold),
            "threshold_number": req.number(threshold),
            "cells": [(req.display(c.value), c.passed) for c in checks],
            "numbers": [(req.number(c.value, 3), c.passed) for c in checks],
            "paper": req.paper_text,
        })  # fmt: skip
    return rows


def _embed(path: Path, caption: str = "") -> str:
    mime = {".png": "image/png", ".gif": "image/gif", ".mp4": "video/mp4"}[path.suffix.lower()]
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    cap = f"<figcaption>{html.escape(caption)}</figcaption>" if caption else ""
    if mime == "video/mp4":
        return f'<figure><video controls loop src="data:{mime};base64,{data}"></video>{cap}</figure>'
    return f'<figure><img alt="{html.escape(path.stem)}" src="data:{mime};base64,{data}">{cap}</figure>'


def _page(title: str, provenance: dict, sections: list[str]) -> str:
    meta = " · ".join(f"{html.escape(k)}: {html.escape(str(v))}" for k, v in provenance.items())
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>"
        f'<h1>{html.escape(title)}</h1><p class="meta">{meta}</p>' + "".join(sections) + "</body></html>\n"
    )


def _provenance(scenario: Scenario | SpatialScenario, extra: dict) -> dict:
    from ._version import __version__

    return {
        "spacecapture": __version__,
        "scenario hash": data_digest(scenario.model_dump(mode="json")),  # Scenario.digest, either kind
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        **extra,
    }


def _requirements_table(evaluations: dict[str, Evaluation], paper: bool) -> str:
    """The requirements of each run; ``paper``: with the paper's values beside them (its scenario only)."""
    head = "".join(f"<th>{html.escape(name)}</th>" for name in evaluations)
    rows = []
    for row in requirement_rows(evaluations):
        cells = "".join(
            f'<td>{value} <span class="{"pass" if ok else "fail"}">{"pass" if ok else "fail"}</span></td>'
            for value, ok in row["cells"]
        )
        bound = {"<=": "≤", ">=": "≥"}[row["bound"]]
        theirs = f"<td>{html.escape(row['paper'])}</td>" if paper else ""
        rows.append(
            f"<tr><td>{html.escape(row['name'])}</td><td>{bound} {row['threshold']}</td>{cells}{theirs}</tr>"
        )
    verdicts = "".join(
        f'<td><span class="{"pass" if e.all_passed else "fail"}">{"yes" if e.all_passed else "no"}</span>'
        f" ({html.escape(e.status)})</td>"
        for e in evaluations.values()
    )
    stable = "".join(
        f"<td>{'never' if e.stable_since is None else f'{e.stable_since:.2f} s'}</td>"
        for e in evaluations.values()
    )
    head += "<th>paper (combined)</th>" if paper else ""
    return (
        f"<table><tr><th>requirement (Section 4.1)</th><th>threshold</th>{head}</tr>"
        + "".join(rows)
        + f"<tr><td>all passed</td><td></td>{verdicts}{'<td>yes</td>' if paper else ''}</tr>"
        + f"<tr><td>stable since</td><td></td>{stable}{'<td>13 s</td>' if paper else ''}</tr></table>"
    )


def _joules(value: float) -> str:
    """An energy to 0.1 mJ; what rounds to zero is 0, never -0.0000."""
    text = f"{value:.4f}"
    return "0" if float(text) == 0 else text


def _energy_section(name: str, budget: EnergyBudget, figure: Path) -> str:
    rows = "".join(
        f"<tr><td>{html.escape(label)}</td><td>{_joules(first)}</td><td>{_joules(last)}</td></tr>"
        for label, first, last in budget.table()
    )
    peak_axial = 1e3 * float(budget.terms["spring_axial"].max())
    peak_torsion = 1e3 * float(budget.terms["spring_torsional"].max())
    return (
        f'<h3>{html.escape(name)}</h3><div class="grid"><div><table><tr><th>term</th><th>initial [J]</th>'
        f"<th>final [J]</th></tr>{rows}<tr><td>sum</td><td>{_joules(budget.total[0])}</td>"
        f"<td>{_joules(budget.total[-1])}</td></tr></table>"
        f"<p>The balance closes to {100 * budget.closure:.3f} % of the target's initial kinetic energy "
        f"(largest |sum − initial| over the run). {_contact_check(budget)} "
        f"The springs hold at most {peak_axial:.1f} mJ (axial) and "
        f"{peak_torsion:.1f} mJ (torsional) and give it back gradually.</p></div>"
        f"{_embed(figure, 'Energy budget over time; below, the balance.')}</div>"
    )


def _contact_check(budget: EnergyBudget) -> str:
    if budget.contact_check is None or budget.contact_from_force is None:
        return ""
    return (
        f"Independent check of the contact term: the contact's dissipation from the logged contact force and "
        f"the motion of target and plate is {budget.contact_from_force[-1]:.4f} J against the engine's "
        f"{budget.terms['dissipated_contact'][-1]:.4f} J (largest gap {100 * budget.contact_check:.3f} % of "
        "the target's initial kinetic energy)."
    )


def _metrics_table(evaluations: dict[str, Evaluation], spatial: bool = False) -> str:
    """The metrics beside the requirements, described by :data:`~spacecapture.metrics.METRICS` (planar) or
    :data:`~spacecapture.spatial_requirements.SPATIAL_METRICS`."""
    from .metrics import METRICS
    from .spatial_requirements import SPATIAL_METRICS

    head = "".join(f"<th>{html.escape(name)}</th>" for name in evaluations)
    rows = "".join(
        f"<tr><td>{html.escape(text)} [{unit}]</td>"
        + "".join(f"<td>{e.metrics.get(key, float('nan')):.4g}</td>" for e in evaluations.values())
        + "</tr>"
        for key, (unit, text) in (SPATIAL_METRICS if spatial else METRICS).items()
    )
    return f"<table><tr><th>metric</th>{head}</tr>{rows}</table>"


def _momentum_table(evaluations: dict[str, Evaluation]) -> str:
    rows = []
    for name, e in evaluations.items():
        for balance, errors in (e.metrics.get("momentum_balance") or {}).items():
            rows.append(
                f"<tr><td>{html.escape(name)}</td><td>{balance}</td><td>{errors['linear']:.3g}</td>"
                f"<td>{errors['angular']:.3g}</td><td>{100 * errors['relative']:.3g}</td></tr>"
            )
    return (
        "<p>Largest miss of each momentum balance over every 1 s window and the whole run: <b>total</b> "
        "(change of the momentum of chaser and target against the base wrench's impulse; independent of "
        "the contact channel), <b>chaser</b> (against the base impulse minus the contact impulse), "
        "<b>target</b> (against the contact impulse; the contact channel is built from the target's "
        "momentum, so this one holds by construction).</p><table><tr><th>strategy</th><th>balance</th>"
        "<th>linear [N·s]</th><th>angular [N·m·s]</th><th>relative [%]</th></tr>" + "".join(rows) + "</table>"
    )


def _joint_acceleration_note(scenario: Scenario, evaluations: dict[str, Evaluation]) -> str:
    limit = math.degrees(scenario.control.joint_acceleration_limit)
    notes = []
    for name, e in evaluations.items():
        excess, time = e.metrics.get("joint_acceleration_excess", 0.0), e.metrics.get(
            "joint_acceleration_excess_time", 0.0)  # fmt: skip
        if excess > 0:
            notes.append(
                f"{html.escape(name)}: the measured joint accelerations went beyond the {limit:g} °/s² of "
                f"Eq. 26 by up to {math.degrees(excess):.3g} °/s², for {1e3 * time:.0f} ms in all (the "
                "contact kicks the arm; the commanded acceleration stays within the limit)."
            )
        else:
            notes.append(
                f"{html.escape(name)}: the measured joint accelerations stayed within {limit:g} °/s²."
            )
    return "<p>" + "<br>".join(notes) + "</p>"


def _actuator_note(scenario: Scenario | SpatialScenario) -> str:
    act = scenario.chaser.actuators
    if not act.limited:
        return "<p>Actuators unlimited, as in the paper (<code>[chaser.actuators]</code> sets bounds).</p>"

    def show(value, unit):
        if value is None:
            return "unlimited"
        shown = ", ".join(f"{v:g}" for v in value) if isinstance(value, tuple) else value
        return f"{shown} {unit}"

    where = " per axis of the base's own frame" if isinstance(scenario, SpatialScenario) else ""
    return (
        f"<p>Actuator limits{where}: base force {show(act.base_force, 'N')}, base torque "
        f"{show(act.base_torque, 'N·m')}, joint torque {show(act.joint_torque, 'N·m')}.</p>"
    )


def figure_captions(scenario: Scenario | SpatialScenario) -> dict[str, str]:
    """What each figure of a run shows and which requirement of Section 4.1 it checks, with the scenario's
    own thresholds (the shaded interval: the final stable state; right of Fig. 12-15 and 17: the impact)."""
    if isinstance(scenario, SpatialScenario):
        return _spatial_captions(scenario)
    req = scenario.requirements
    window = f"over the last {req.stable_time:g} s (dotted)"
    return {
        "fig12_distance": f"Fig. 12: distance from the contact face to the target; requirement (a), at most "
        f"{req.distance * 100:g} cm {window}. Right: the impact.",
        "fig13_relative_attitude": "Fig. 13: attitude of the plate relative to the target's face (no "
        "requirement; the paper's figure). Right: the impact.",
        "fig14_target_velocity": "Fig. 14: the target's speed relative to the base; requirement (b), at "
        f"most {req.velocity * 100:g} cm/s {window}. Right: the impact.",
        "fig15_target_angular_velocity": "Fig. 15: the target's angular velocity relative to the base; "
        f"requirement (b), at most {math.degrees(req.angular_velocity):g} deg/s {window}. Right: the impact.",
        "fig16_base_pose": "Fig. 16: the base's displacement and rotation from where it started; requirement "
        f"(c), at most {req.base_position * 100:g} cm and {math.degrees(req.base_attitude):g} deg over the "
        "whole run.",
        "fig17_contact_force": "Fig. 17: the contact force the engine applied (compressive, along the tool "
        "axis; light: raw samples, dark: 50 ms mean); requirement (d), at most "
        f"{req.contact_force:g} N {window}. Right: the impact.",
        "fig18_joint_angles": "Fig. 18: joint angles with the limits of Eq. 26 (dotted).",
        "fig19_joint_rates": "Fig. 19: joint rates with the limits of Eq. 26 (dotted).",
        "fig20_joint_accelerations": "Fig. 20: joint accelerations, what was asked of the plant, with the "
        "limit of Eq. 26 (dotted).",
    }


def _spatial_captions(scenario: SpatialScenario) -> dict[str, str]:
    """The captions of a spatial run's figures (:mod:`spacecapture.plotting.spatial_capture`)."""
    from .requirements import REQUIREMENT

    req = scenario.requirements

    def limit(key: str) -> str:
        r = REQUIREMENT[key]
        return f"requirement {r.name[:3]}, at most {r.display(getattr(req, r.field))}"

    window = f"over the last {req.stable_time:g} s (dotted); shaded: the stable state. Right: the impact."
    whole = "over the whole run (dotted). Right: the impact."
    return {
        "a_distance": f"Distance from the contact face's centre to the target's box; {limit('a_distance')} "
        + window,
        "b_target_speed": "The target's speed relative to the base (the magnitude of the difference of the "
        f"two centres of mass' velocities); {limit('b_velocity')} {window}",
        "b_target_spin": "The target's angular velocity relative to the base, its magnitude; "
        f"{limit('b_angular_velocity')} {window}",
        "c_base_displacement": f"The base's displacement from where it started; {limit('c_base_position')} "
        + whole,
        "c_base_rotation": "The angle of the base's rotation from its initial attitude (about any axis); "
        f"{limit('c_base_attitude')} {whole}",
        "d_contact_force": "The contact force the engine applied (compressive, along the face's outward "
        f"normal; light: raw samples, dark: 50 ms mean); {limit('d_contact_force')} {window}",
        "actuators_base_force": "The base force along each of the base's own axes, applied (solid) and asked "
        "by the controller (dashed, where they differ), with the thrusters' bound per axis "
        "(chaser.actuators.base_force).",
        "actuators_base_torque": "The base torque about each of the base's own axes, applied and asked, with "
        "the wheels' bound per axis (chaser.actuators.base_torque).",
        "actuators_joint_torques": "Each joint's torque, applied and asked, with its bound "
        "(chaser.actuators.joint_torque).",
        "actuators_joint_rates": "Each joint's rate with the limit of Eq. 26 (control.joint_rate_limit).",
        "actuators_joint_angles": "Each joint's angle with the limits of Eq. 26 (control.joint_angle_limits; "
        "a user's arm: its file's ranges by default).",
    }


def _recorded_section(recorded: dict[str, dict[str, Any]]) -> list[str]:
    """What each run's metadata records of its controller (``result_metadata``): the design rules'
    settings, each with its rule, the capture plan, the allocation's counts, the profile; [] if nothing."""
    sections = []
    for name, data in recorded.items():
        design = data.get("design") or {}
        rules = design.get("rules", {})
        rows = [(f"setting {k}", v, rules.get(k, "")) for k, v in design.get("settings", {}).items()]
        rows += [(f"plan {k}", v, "") for k, v in (design.get("plan") or {}).items()]
        for part in ("allocation", "profile"):
            rows += [(f"{part} {k}", v, "") for k, v in (data.get(part) or {}).items()]
        rows += [(k, data[k], "") for k in ("controller_model", "implementation") if k in data]
        if not rows:
            continue
        body = "".join(f"<tr><td>{html.escape(key)}</td><td>{html.escape(_shown(value))}</td>"
                       f"<td>{html.escape(str(rule))}</td></tr>" for key, value, rule in rows)  # fmt: skip
        sections.append(f"<h3>{html.escape(name)}</h3><table><tr><th>recorded</th><th>value (SI)</th>"
                        f"<th>rule</th></tr>{body}</table>")  # fmt: skip
    return ["<h2>Design settings and plan</h2>", *sections] if sections else []


def _shown(value: Any) -> str:
    """A recorded value in a table cell: numbers to 4 significant digits, lists of them likewise."""
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_shown(v) for v in value) + "]"
    return str(value)


def capture_report(  # noqa: PLR0913 (the parts of a page, each optional but the first five)
    path: Path,
    scenario: Scenario | SpatialScenario,
    evaluations: dict[str, Evaluation],
    figures: dict[str, Path],
    budgets: dict[str, tuple[EnergyBudget, Path]],
    *,
    animation: Path | None = None,
    extra: dict | None = None,
    faults: dict[str, str] | None = None,
    interactive: str = "",
    recorded: dict[str, dict[str, Any]] | None = None,
    accounts: dict[str, dict[str, Any]] | None = None,
) -> Path:
    """The report of ``spacecapture run`` (one strategy) or ``compare`` (several), planar or spatial;
    ``faults``: the traceback of each strategy whose controller raised; ``recorded``: what each run's
    metadata records of its controller (its design settings and plan); ``accounts``: a spatial run's
    momentum and energy (:func:`~spacecapture.spatial_momentum.spatial_accounts`), with its energy
    accounting's ``figure``."""
    names = ", ".join(evaluations)
    sections = [
        "<h2>Requirements of Section 4.1</h2>",
        _requirements_table(evaluations, is_papers_scenario(scenario)),
    ]
    for name, text in (faults or {}).items():
        sections += [f"<h2>Controller fault ({html.escape(name)})</h2>", f"<pre>{html.escape(text)}</pre>"]
    if animation is not None:
        sections += [
            "<h2>Animation</h2>",
            _embed(
                animation,
                "The capture as MuJoCo renders it from the saved states (or drawn in 2-D where "
                "no OpenGL context exists), to scale; red: the contact force on the target, blue: the base "
                "force, each scaled to the run's largest. Half real time through the impact, real time "
                "through the contact, faster after (the speed is on screen); the verdict at the end.",
            ),
        ]
    if interactive:
        sections += ["<h2>Zoom and read off</h2>", "<p class='meta'>The requirements' time series: drag to "
                     "zoom (the impact is in the first seconds), double-click to reset, hover to read a "
                     "value; the thresholds dotted.</p>", interactive]  # fmt: skip
    sections += _figures_section(scenario, figures)
    sections += _recorded_section(recorded or {})
    planar = isinstance(scenario, Scenario)
    sections += ["<h2>Metrics beside the requirements</h2>", _actuator_note(scenario),
                 _metrics_table(evaluations, spatial=not planar)]  # fmt: skip
    if isinstance(scenario, Scenario):  # the planar metrics' and accounts (not built in 3-D yet)
        sections += [_joint_acceleration_note(scenario, evaluations), "<h2>Momentum accounting</h2>",
                     _momentum_table(evaluations)]  # fmt: skip
    if accounts:
        sections += _spatial_accounts(accounts)
    if budgets:
        sections.append("<h2>Energy budget</h2>")
        sections += [_energy_section(name, budget, fig) for name, (budget, fig) in budgets.items()]
    sections += ["<h2>Scenario</h2>", f"<pre>{html.escape(scenario_to_toml(scenario, header=False))}</pre>"]
    page = _page(f"spacecapture — {names}", _provenance(scenario, extra or {}), sections)
    write_file(path, page)
    return path


def _spatial_accounts(accounts: dict[str, dict[str, Any]]) -> list[str]:
    """The momentum and energy accounting of spatial runs (:func:`~.spatial_momentum.spatial_accounts`),
    each run's energy figure where given."""
    momentum = "".join(f"<tr><td>{html.escape(name)}</td><td>{a['momentum']['linear']:.3g}</td>"
                       f"<td>{a['momentum']['angular']:.3g}</td></tr>"
                       for name, a in accounts.items())  # fmt: skip
    terms = (("mechanical_initial", "mechanical energy at the start"), ("mechanical_final", "at the end"),
             ("base_work", "work of the base's thrusters and wheels"), ("joint_work", "work of the joints"),
             ("spring_damping", "dissipated by the end-effector's dampers"),
             ("contact", "work of the contact (the remainder; < 0: dissipated)"),
             ("contact_largest", "the contact's largest (> 0 only by the accounting's error)"))  # fmt: skip
    caption = ("the mechanical energy and, from the start, each term; the contact's work is the remainder "
               "(its curve is the balance, not a check of it).")  # fmt: skip
    shown = [_embed(a["figure"], f"Energy accounting ({name}): {caption}") for name, a in accounts.items()
             if "figure" in a]  # fmt: skip
    head = "".join(f"<th>{html.escape(name)}</th>" for name in accounts)
    energy = "".join(f"<tr><td>{html.escape(text)}</td>"
                     + "".join(f"<td>{_joules(a['energy'][key])}</td>" for a in accounts.values()) + "</tr>"
                     for key, text in terms)  # fmt: skip
    return [
        "<h2>Momentum and energy accounting</h2>",
        "<p>The total momentum balance (chaser and target: the base's thrusters and wheels are the only "
        "external action): its largest miss over the run, relative to the largest impulse of its kind.</p>"
        f"<table><tr><th>strategy</th><th>linear</th><th>angular</th></tr>{momentum}</table>",
        "<p>The energy [J] from MuJoCo's mechanical energy, the actuators' work and the dampers' "
        "dissipation; the contact's work is what remains.</p>"
        f"<table><tr><th>term</th>{head}</tr>{energy}</table>",
        '<div class="grid">',
        *shown,
        "</div>",
    ]


def _figures_section(scenario: Scenario | SpatialScenario, figures: dict[str, Path]) -> list[str]:
    """The run's figures in a grid, each with its caption: the paper's Fig. 12-20 (planar), or the
    requirements in 3-D and the actuators (spatial)."""
    planar = isinstance(scenario, Scenario)
    title = "Figures 12–20" if planar else "Figures: the requirements in 3-D, the actuators"
    captions = figure_captions(scenario)
    shown = [_embed(p, captions.get(name, name.replace("_", " "))) for name, p in figures.items()]
    return [f'<h2>{title}</h2><div class="grid">', *shown, "</div>"]


#: Columns of the model-validation table (Section 4.2).
VALIDATION_COLUMNS = ("coordinate", "ours, whole run [%]", "ours, 3–5 s [%]", "paper, 3–5 s [%]",
                      "trajectory max |Δq|")  # fmt: skip


def validation_rows(summary: dict) -> list[tuple[str, ...]]:
    """The model-validation table as text, one row per coordinate (columns ``VALIDATION_COLUMNS``)."""
    paper = summary["paper_max_rel_error_percent_3_5s"]
    window = summary.get("statewise_rel_error_3_5s") or {}
    return [
        (
            name,
            f"{100 * value:.2e}",
            f"{100 * window[name]:.2e}" if name in window else "–",
            f"{paper[name]:.2f}" if name in paper else "–",
            f"{summary['trajectory_max_abs_error'][name]:.2e}",
        )
        for name, value in summary["statewise_max_rel_error"].items()
    ]


def validation_report(path: Path, scenario: Scenario | SpatialScenario, summary: dict,
                      figures: dict[str, Path]) -> Path:  # fmt: skip
    """The report of ``spacecapture validate``: the model against the engine (Section 4.2)."""
    head = "".join(f"<th>{html.escape(c)}</th>" for c in VALIDATION_COLUMNS)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(cell)}</td>" for cell in row) + "</tr>"
        for row in validation_rows(summary)
    )
    table = f"<table><tr>{head}</tr>{body}</table>"
    note = (
        f"<p>Constant joint torques {summary['joint_torques']} N·m for {summary['duration']:g} s, no base "
        f"control, no contact; {summary['integrator']} at {summary['physics_step']:g} s; model back end "
        f"{summary['model_backend']}. Relative error: largest |model − engine| over the largest |engine|.</p>"
    )
    sections = ["<h2>Model against engine (Section 4.2)</h2>", table, note, '<div class="grid">']
    captions = figure_captions(scenario)
    sections += [_embed(p, captions.get(name, name.replace("_", " "))) for name, p in figures.items()]
    sections += [
        "</div><h2>Scenario</h2>",
        f"<pre>{html.escape(scenario_to_toml(scenario, header=False))}</pre>",
    ]
    page = _page("spacecapture — model validation", _provenance(scenario, {}), sections)
    write_file(path, page)
    return path


def _success_table(summary: dict) -> str:
    from .requirements import REQUIREMENTS

    head = "".join(f"<th>{html.escape(r.label)}</th>" for r in REQUIREMENTS)
    rows = []
    for strategy, success in summary["success"].items():
        overall = success["overall"]

        def cell(entry: dict) -> str:
            low, high = entry["ci95"]
            interval = f"<span class='meta ci'>[{100 * low:.0f}, {100 * high:.0f}] %</span>"
            return f"<td class='rate'>{100 * entry['rate']:.0f} % {interval}</td>"

        cells = "".join(cell(success["requirements"][r.key]) for r in REQUIREMENTS)
        rows.append(
            f"<tr><td>{html.escape(strategy)}</td><td>{overall['runs']}</td>{cell(overall)}{cells}</tr>"
        )
    return (
        "<div class='wide'><table><tr><th>strategy</th><th>runs</th><th>all five</th>"
        + head
        + "</tr>"
        + "".join(rows)
        + "</table></div><p class='meta'>Rates with their Wilson 95 % intervals"
        + (
            f"; {summary['replicates']} runs that repeat another run of their strategy exactly (the same "
            "scenario, no noise drawn) are counted once"
            if summary.get("replicates")
            else ""
        )
        + ".</p>"
    )


def _outcome_table(summary: dict) -> str:
    """Every scenario per strategy: captured, impossible by the bound, unexplained (``summary.outcomes``)."""
    rows = []
    for strategy, o in summary["outcomes"].items():
        cells = "".join(f"<td>{o[k]} <span class='meta'>({100 * o[k + '_share']:.0f} %)</span></td>"
                        for k in ("captured", "impossible", "unexplained"))  # fmt: skip
        broken, foreseen = o["captured_although_impossible"], o.get("foreseen", 0)
        rows.append(f"<tr><td>{html.escape(strategy)}</td><td>{o['scenarios']}</td>{cells}<td>{foreseen}</td>"
                    f"<td>{broken}</td></tr>")  # fmt: skip
    return (
        "<p>Each scenario of each strategy: captured (all five met), impossible by the bound (not captured, "
        "and <code>min_time</code> of <code>spacecapture.feasibility</code>, the least capture time no "
        "controller can beat, leaves no room for the stable window) or unexplained (not captured although "
        "the bound allows it); of the unexplained, those the strategy's own plan said before the run it "
        "could not capture (rule P of allocated's design rules: a prediction, not a bound). The last "
        "column counts captures the bound calls impossible: 0 where it holds.</p><table><tr><th>strategy"
        "</th><th>scenarios</th><th>captured</th><th>impossible by the bound</th><th>unexplained</th><th>"
        "of which the plan foresaw</th><th>captured although impossible</th></tr>"
        + "".join(rows)
        + "</table>"
    )


def _paired_table(summary: dict) -> str:
    if not summary.get("paired"):
        return "<p>One strategy: nothing to pair.</p>"
    rows = "".join(
        f"<tr><td>{html.escape(p['a'])}</td><td>{html.escape(p['b'])}</td><td>{p['both']}</td>"
        f"<td>{p['only_a']}</td><td>{p['only_b']}</td><td>{p['neither']}</td><td>{p['p_value']:.3g}</td></tr>"
        for p in summary["paired"]
    )
    return (
        "<p>Each scenario was run by every strategy with the same values; a pair counts the scenarios where "
        "both, only one or neither met all five requirements. p: the exact McNemar test on the discordant "
        "scenarios.</p><table><tr><th>a</th><th>b</th><th>both</th><th>only a</th><th>only b</th>"
        f"<th>neither</th><th>p</th></tr>{rows}</table>"
    )


def _worst_runs(summary: dict) -> str:
    """The worst failed runs of each strategy, with the command that reproduces each (passed runs are not
    worst runs)."""
    items = []
    for strategy, entry in summary["strategies"].items():
        failed_cases = [case for case in entry["worst"] if not case.get("all_passed")]
        if not failed_cases:
            items.append(f"<li>{html.escape(strategy)}: every run met all five</li>")
        for case in failed_cases:
            failed = ", ".join(case["failed"]) or "none failed"
            items.append(
                f"<li>{html.escape(strategy)}, run {case['index']} ({html.escape(case['status'])}; "
                f"{html.escape(failed)}): <code>{html.escape(case['command'])}</code></li>"
            )
    return "<ul>" + "".join(items) + "</ul>"


def campaign_report(path: Path, campaign, summary: dict) -> Path:
    """The report of ``spacecapture campaign``: success rates, each strategy's scenarios sorted into
    captured, impossible by the bound and unexplained, the paired comparison, success maps, margin
    histograms and the worst runs with the command that reproduces each."""
    sections = ["<h2>Success per strategy</h2>", _success_table(summary)]
    if summary.get("outcomes"):
        sections += ["<h2>Captured, impossible, unexplained</h2>", _outcome_table(summary)]
    sections += ["<h2>Paired comparison</h2>", _paired_table(summary)]
    if summary.get("success_map"):
        sections += ["<h2>Success maps</h2>", _embed(Path(summary["success_map"]))]
    if summary.get("margins"):
        sections += ["<h2>Margins</h2>", _embed(Path(summary["margins"]))]
    import tomlkit

    described = tomlkit.dumps(campaign.model_dump(mode="json", exclude_none=True, exclude_defaults=True))
    sections += ["<h2>Worst runs</h2>", _worst_runs(summary), "<h2>Campaign</h2>",
                 f"<pre>{html.escape(described)}</pre>"]  # fmt: skip
    extra = {"runs": summary["runs"], "source": campaign.source}
    from .scenario.files import any_scenario_from_dict

    page = _page(
        "spacecapture — campaign", _provenance(any_scenario_from_dict(campaign.base), extra), sections
    )
    write_file(path, page)
    return path


def _tuned_what(tune: Any, counts: tuple[int, int | None]) -> list[str]:
    """What a study tuned: the strategy, its base scenario, each parameter's range, and the scenarios it was
    scored on (training) and checked on (held out; ``counts``: how many of each), as the tune file gives
    them."""
    section = tune.file.tune
    params = "".join(
        f"<tr><td><code>{html.escape(p.key)}</code></td><td>{html.escape(str(p.low))}</td>"
        f"<td>{html.escape(str(p.high))}</td><td>{'log' if p.log else 'linear'}</td></tr>"
        for p in tune.file.parameter
    )

    def values(v: dict[str, Any]) -> str:
        given = v["values"] if "values" in v else [f"{k} {x}" for k, x in v.items() if k != "key"]
        return ", ".join(map(str, given))

    def grid(vary: list[dict[str, Any]], count: int) -> str:
        keys = "; ".join(
            f"<code>{html.escape(str(v.get('key')))}</code> {html.escape(values(v))}" for v in vary
        )
        return f"{count} scenarios: {keys or 'the base scenario alone'}"

    training = grid(tune.file.vary, counts[0])
    held = grid(tune.file.validate_, counts[1]) if counts[1] is not None else "none"
    scenario = html.escape(section.scenario or "the paper's scenario")
    each = f"{section.duration:g} s" if section.duration else "the scenario's duration"
    return [
        "<h2>What was tuned</h2>",
        f"<p>Strategy <b>{html.escape(section.strategy)}</b> on <code>{scenario}</code>, "
        f"{section.trials} trials (seed {section.seed}), each run {each}.</p>",
        f"<table><tr><th>parameter</th><th>low</th><th>high</th><th>scale</th></tr>{params}</table>",
        f"<p>Training (scored): {training}.<br>Held out (never seen by the optimizer): {held}.</p>",
    ]


def tune_report(path: Path, study: Any, summary: dict[str, Any], tune: Any = None,
                counts: tuple[int, int | None] = (0, None)) -> Path:  # fmt: skip
    """The page of ``spacecapture tune``: what was tuned and on which scenarios (``tune``, the loaded tune
    file; ``counts``, its training and held-out scenarios), the optimization history, the parameters'
    importances and the validation of the best parameters against the starting ones on the held-out
    scenarios."""
    import optuna
    from matplotlib.ticker import MaxNLocator

    from .plotting._common import plt, save

    scores = [(t.number, t.value) for t in study.trials if t.value is not None]
    fig, ax = plt.subplots(figsize=(7, 3))
    if scores:
        numbers, values = zip(*scores, strict=True)
        ax.plot(numbers, values, "o", ms=3, label="trial")
        ax.plot(numbers, [max(values[: i + 1]) for i in range(len(values))], "-", label="best so far")
    ax.set_xlabel("trial")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # trials are whole numbers
    ax.set_ylabel("score [training scenarios met + margin]")
    ax.set_title("Optimization history")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    history = save(fig, path.with_name("history.png"))
    sections = _tuned_what(tune, counts) if tune is not None else []
    sections += [
        "<h2>Optimization history</h2>",
        _embed(
            history,
            "Each trial's score (the number of training "
            "scenarios that met all five requirements, ties broken by the margins) and the best so far.",
        ),
    ]
    complete = [t for t in study.trials if t.value is not None]
    if len(complete) >= 2 and len(complete[0].params) >= 1:
        import warnings

        try:
            with warnings.catch_warnings():  # equal importances (all trials alike) are shown, not warned of
                warnings.simplefilter("ignore")
                shown = {k: f"{v:.3f}" for k, v in optuna.importance.get_param_importances(study).items()}
        except (RuntimeError, ValueError) as exc:
            shown = {"(not computed)": str(exc)}
        rows = "".join(
            f"<tr><td>{html.escape(k)}</td><td>{html.escape(v)}</td></tr>" for k, v in shown.items()
        )
        sections += ["<h2>Parameter importances</h2>",
                     f"<table><tr><th>parameter</th><th>importance</th></tr>{rows}</table>"]  # fmt: skip
    best = summary["best"]
    params = "".join(f"<tr><td>{html.escape(k)}</td><td>{v:.6g}</td></tr>" for k, v in best["params"].items())
    sections += [f"<h2>Best: trial {best['number']}, score {best['score']:.4f}</h2>",
                 f"<table><tr><th>parameter [SI]</th><th>value</th></tr>{params}</table>"]  # fmt: skip
    if "validation" in summary:
        v = summary["validation"]
        head = ("scenarios", "best meets all five", "start meets all five", "only best", "only start",
                "p (exact McNemar)")  # fmt: skip
        cells = (
            v["scenarios"],
            v["tuned"],
            v["start"],
            v["only_tuned"],
            v["only_start"],
            f"{v['p_value']:.3g}",
        )
        sections += ["<h2>Held-out scenarios (never seen by the optimizer)</h2>",
                     "<table><tr>" + "".join(f"<th>{h}</th>" for h in head) + "</tr><tr>"
                     + "".join(f"<td>{c}</td>" for c in cells) + "</tr></table>"]  # fmt: skip
    write_file(path, _page("spacecapture tune", {"trials": len(study.trials)}, sections))
    return path
