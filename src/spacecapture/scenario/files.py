"""Scenario files: TOML in, validated :class:`Scenario` out, and the commented TOML a user edits.

A scenario file is TOML. Plain numbers are SI; a string with a unit (``"1.4 deg/s"``) is converted on load.
A file overrides only what it names; a ``[[chaser.links]]`` list replaces the whole list.
"""

from __future__ import annotations

import copy
import re
import tomllib
import typing
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from ..errors import ScenarioError
from .schema import Dim, Scenario
from .spatial import NOT_BUILT, SpatialScenario, dimension_of, planar_refusals

__all__ = [
    "any_scenario_from_dict", "default_dict", "format_validation_error", "load_any_scenario", "load_scenario",
    "merge", "read_small_file", "scenario_data", "scenario_from_dict", "scenario_to_toml",
    "spatial_scenario_from_dict",
]  # fmt: skip


# Keys whose default depends on other keys: left unset when a file is merged over the defaults.
_DERIVED_DEFAULTS = (
    ("initial", "arm_angles"),
    ("validation", "joint_torques"),
    ("control", "joint_angle_limits"),
    ("control", "base_kp"),
    ("control", "base_kd"),
)


def _format_loc(loc: tuple[Any, ...]) -> str:
    """A pydantic location as the key a user wrote: the members of a union ("tuple[...]",
    "function-before[...]") are not keys and are left out."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif str(part).isidentifier():
            out += ("." if out else "") + str(part)
    return out


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str] | None:
    """The keys allowed at ``loc`` (a pydantic error location) of ``model``."""
    current: Any = model
    for part in loc:
        if isinstance(part, int):
            continue
        fields = getattr(current, "model_fields", None)
        field = fields.get(part) if isinstance(fields, dict) else None
        if field is None:
            return None
        annotation = field.annotation
        args = getattr(annotation, "__args__", ())
        candidates = [annotation, *args]
        nxt = next((c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None)
        if nxt is None:
            return None
        current = nxt
    fields = getattr(current, "model_fields", None)
    return sorted(fields) if isinstance(fields, dict) else None


def format_validation_error(exc: ValidationError, source: str = "scenario",
                            model: type[BaseModel] = Scenario) -> str:  # fmt: skip
    """One line per problem: field, value, what is allowed (``model``: the schema validated against)."""
    lines: list[str] = []
    seen: set[str] = set()
    for err in exc.errors():
        loc = tuple(err.get("loc", ()))
        where = _format_loc(loc)
        if where and where in seen:  # the other members of a union, about the same key
            continue
        seen.add(where)
        value = err.get("input")
        kind = err.get("type", "")
        msg = err.get("msg", "")
        if kind == "extra_forbidden":
            allowed = _allowed_keys(model, loc[:-1])
            hint = f"; allowed keys here: {', '.join(allowed)}" if allowed else ""
            lines.append(f"{source}: unknown key '{where}'{hint}")
            continue
        msg = msg.removeprefix("Value error, ")
        if where and isinstance(value, dict):  # a check across a section's keys: its message names them
            lines.append(f"{source}: {where}: {msg}")
        elif where:
            lines.append(f"{source}: {where} = {value!r}: {msg}")
        else:  # a check across keys, one line per problem
            lines.extend(f"{source}: {line}" for line in msg.splitlines())
    return "\n".join(lines)


def merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def default_dict() -> dict[str, Any]:
    """The paper's scenario as plain data, with the derived defaults left unset."""
    data = Scenario().model_dump()
    for section, key in _DERIVED_DEFAULTS:
        data[section][key] = None
    return data


def scenario_from_dict(data: dict[str, Any], source: str = "scenario") -> Scenario:
    """Validate ``data`` merged over the defaults. Raises :class:`ScenarioError`."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: expected a table of sections, got {type(data).__name__}")
    data = _planar_data(data, source)
    try:
        return Scenario.model_validate(merge(default_dict(), data))
    except ValidationError as exc:
        raise ScenarioError(format_validation_error(exc, source)) from None


def _planar_data(data: dict[str, Any], source: str) -> dict[str, Any]:
    """``data`` of a planar scenario without its ``chaser.dimension = "planar"`` (the planar schema is the one
    it always was); a spatial scenario, or a spatial value in a planar one, a :class:`ScenarioError`."""
    if dimension_of(data, source) == "spatial":
        raise ScenarioError(f'{source}: chaser.dimension = "spatial": {NOT_BUILT}')
    problems = planar_refusals(data, source)
    if problems:
        raise ScenarioError("\n".join(problems))
    chaser = data.get("chaser")
    if isinstance(chaser, dict) and "dimension" in chaser:
        data = {**data, "chaser": {k: v for k, v in chaser.items() if k != "dimension"}}
    return data


def spatial_scenario_from_dict(data: dict[str, Any], source: str = "scenario") -> SpatialScenario:
    """Validate spatial scenario data merged over the defaults (keys left out keep them: the paper's chaser
    and target with Table 1's full inertias, every joint about z; a ``[[chaser.links]]`` list replaces the
    whole list). Raises :class:`ScenarioError`, one line per problem."""
    defaults = SpatialScenario().model_dump()
    chaser = data.get("chaser") if isinstance(data, dict) else None
    if isinstance(chaser, dict) and chaser.get("arm") is not None:
        del defaults["chaser"]["links"]  # a user's arm is the chain: the paper's links are not its default
    defaults["initial"]["arm_angles"] = None  # derived from the links given
    defaults["control"]["joint_angle_limits"] = None
    defaults["validation"]["joint_torques"] = None
    try:
        return SpatialScenario.model_validate(merge(defaults, data))
    except ValidationError as exc:
        raise ScenarioError(format_validation_error(exc, source, SpatialScenario)) from None


def any_scenario_from_dict(data: dict[str, Any], source: str = "scenario") -> Scenario | SpatialScenario:
    """Planar (:func:`scenario_from_dict`) or spatial (:func:`spatial_scenario_from_dict`) scenario data,
    as its ``chaser.dimension`` says, for what takes both (``mjcf``, ``scenario show``, campaigns). Raises
    :class:`ScenarioError`."""
    if dimension_of(data, source) == "spatial":
        return spatial_scenario_from_dict(data, source=source)
    return scenario_from_dict(data, source=source)


def load_any_scenario(path: str | Path | None = None) -> Scenario | SpatialScenario:
    """A planar (:func:`load_scenario`) or spatial (``chaser.dimension = "spatial"``,
    :class:`~spacecapture.scenario.spatial.SpatialScenario`) scenario file (:func:`any_scenario_from_dict`).
    Raises :class:`ScenarioError`."""
    if path is None:
        return Scenario()
    return any_scenario_from_dict(_toml_of(Path(path)), source=str(path))


def _toml_of(path: Path) -> dict[str, Any]:
    """A scenario file's data, its ``chaser.arm`` (a user's arm file) anchored at the file's folder."""
    text = read_small_file(path, "scenario file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    if isinstance(data.get("campaign"), dict) or "vary" in data:
        raise ScenarioError(f"{path}: a campaign file ([campaign], [[vary]]), not a scenario: 'spacecapture "
                            f"campaign {path}' runs it")  # fmt: skip
    chaser = data.get("chaser")
    if isinstance(chaser, dict) and isinstance(chaser.get("arm"), str):
        chaser["arm"] = str(path.parent / Path(chaser["arm"]).expanduser())
    return data


def scenario_data(path: str | Path) -> dict[str, Any]:
    """A scenario file's raw data (TOML, unvalidated), as its loaders read it: relative paths in it (a
    user's arm, ``chaser.arm``) taken from the file's folder. Raises :class:`ScenarioError`."""
    return _toml_of(Path(path))


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Load and validate a scenario file; with no path, the paper's scenario.

    Parameters
    ----------
    path : str or Path, optional
        A TOML file. Keys it leaves out keep their defaults.

    Raises
    ------
    ScenarioError
        If the file cannot be read or parsed, or a key or value is not allowed.
    """
    if path is None:
        return Scenario()
    return scenario_from_dict(_toml_of(Path(path)), source=str(path))


#: A scenario or campaign file larger than this is refused unread (they are a few kB).
MAX_FILE_BYTES = 1 << 20

#: The deepest nesting of arrays and inline tables a file may have (the formats need 3; Python's TOML
#: parser recurses once per level and ends in a RecursionError near 1000).
MAX_NESTING = 32

#: What TOML does not count as nesting: its strings (multi-line first) and comments, left to right.
_TOML_OPAQUE = re.compile(r'"""[\s\S]*?"""|\'\'\'[\s\S]*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*')


def _nesting(text: str) -> int:
    """How deep the arrays and inline tables of the TOML ``text`` nest (brackets outside strings and
    comments), found without parsing it."""
    depth = deepest = 0
    for bracket in re.findall(r"[\[\]{}]", _TOML_OPAQUE.sub("", text)):
        depth = depth + 1 if bracket in "[{" else max(depth - 1, 0)
        deepest = max(deepest, depth)
    return deepest


def read_small_file(path: Path, what: str) -> str:
    """The text of a regular file of at most ``MAX_FILE_BYTES`` whose arrays and inline tables nest at
    most ``MAX_NESTING`` deep; :class:`ScenarioError` otherwise (a folder, a device such as /dev/zero, a
    missing or unreadable file, a nesting the TOML parser would recurse through)."""
    try:
        if not path.is_file():
            kind = "missing" if not path.exists() else "not a regular file"
            raise ScenarioError(f"{path}: cannot read {what} ({kind})")
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ScenarioError(f"{path}: {what} of {size} bytes; at most {MAX_FILE_BYTES} are read")
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: {what} is not UTF-8 text") from None
    depth = _nesting(text)
    if depth > MAX_NESTING:
        raise ScenarioError(f"{path}: {what} nests arrays or inline tables {depth} deep; at most "
                            f"{MAX_NESTING} levels are read")  # fmt: skip
    return text


def _field_units(info: Any) -> list[str]:
    """Units of a field: one for a quantity, one per entry for a tuple of quantities."""
    dims = [m for m in info.metadata if isinstance(m, Dim)]
    if dims:
        return [dims[0].unit]
    units: list[str] = []

    def collect(tp: Any) -> None:
        if hasattr(tp, "__metadata__"):
            units.extend(m.unit for m in tp.__metadata__ if isinstance(m, Dim))
        else:
            for arg in typing.get_args(tp):  # tuple[...], tuple[..., ...], X | None
                collect(arg)

    collect(info.annotation)
    if len(set(units)) == 1:
        return units[:1]
    return units


def _field_comment(info: Any) -> str:
    parts = [info.description or ""]
    units = [u or "-" for u in _field_units(info)]
    if units:
        parts.append(f"[{', '.join(units)}]")
    return " ".join(p for p in parts if p)


def _fill_table(table: Any, model: BaseModel) -> None:
    import tomlkit

    for name, info in type(model).model_fields.items():
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            continue
        if isinstance(value, tuple) and value and isinstance(value[0], BaseModel):
            continue
        if value is None:  # unset (unlimited): TOML has no null, so the key is shown commented out
            table.add(tomlkit.comment(f"{name} = ...  # {_field_comment(info)}"))
            continue
        item = tomlkit.item(list(value) if isinstance(value, tuple) else value)
        comment = _field_comment(info)
        if comment:
            item.comment(comment)
        table.add(name, item)
    for name, info in type(model).model_fields.items():
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            sub = tomlkit.table()
            if info.description:
                sub.comment(info.description)
            _fill_table(sub, value)
            table.add(name, sub)
        elif isinstance(value, tuple) and value and isinstance(value[0], BaseModel):
            array = tomlkit.aot()
            for element in value:
                sub = tomlkit.table()
                _fill_table(sub, element)
                array.append(sub)
            table.add(name, array)


def scenario_to_toml(scenario: Scenario | SpatialScenario | None = None, *, header: bool = True) -> str:
    """The full scenario (planar or spatial) as commented TOML (SI units), for a user to edit."""
    import tomlkit

    scenario = scenario or Scenario()
    doc = tomlkit.document()
    if header:
        doc.add(tomlkit.comment("spacecapture scenario. Plain numbers are SI; a string with a unit, such as"))
        doc.add(tomlkit.comment('"1.4 deg/s" or "0.5 N*m/deg", is converted on load. Keys left out keep'))
        doc.add(
            tomlkit.comment("their defaults (the paper's values); [[chaser.links]] replaces the whole list.")
        )
        doc.add(tomlkit.nl())
    _fill_table(doc, scenario)
    return tomlkit.dumps(doc)
