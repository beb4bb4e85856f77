"""Reading physical quantities: plain numbers are SI, strings carry their unit and are converted on load."""

from __future__ import annotations

import math
import re
from functools import cache, lru_cache
from typing import Any

#: The SI unit each dimension of the scenario format is stored in.
SI_UNITS: dict[str, str] = {
    "mass": "kg",
    "length": "m",
    "inertia": "kg*m**2",
    "angle": "rad",
    "time": "s",
    "speed": "m/s",
    "angular_speed": "rad/s",
    "angular_acceleration": "rad/s**2",
    "force": "N",
    "torque": "N*m",
    "stiffness": "N/m",
    "damping": "N*s/m",
    "angular_stiffness": "N*m/rad",
    "angular_damping": "N*m*s/rad",
    "dimensionless": "",
    "per_second": "1/s",
    "per_second_squared": "1/s**2",
    "frequency": "Hz",
}
#: A random walk's growth per square root of a second, for each dimension a measurement has.
SI_UNITS.update({f"{d}_per_root_time": f"{SI_UNITS[d]}/s**0.5" for d in ("length", "angle")})
SI_UNITS.update({f"{d}_per_root_time": f"{SI_UNITS[d]}*s**-0.5" for d in ("speed", "angular_speed")})


@cache
def _registry():
    import pint  # imported on first use: building the registry costs a few tenths of a second

    return pint.UnitRegistry()


#: A power in a unit string: its operator and its exponent.
_POWER = re.compile(r"(\*\*|\^)\s*\(?\s*([-+]?[0-9.]+)")


def _check_bounded(text: str, shown: str) -> None:
    """Refuse a unit string whose arithmetic could be unbounded before pint evaluates it: powers apply to
    units, with small exponents ("m/s**2"), never to numbers ("9**9**9 kg" would not finish)."""
    if len(text) > 200:
        raise ValueError(f"expected a number in {shown} or a string with a unit; {len(text)} characters "
                         "is not one")  # fmt: skip
    for match in _POWER.finditer(text):
        before = text[: match.start()].rstrip().rstrip("(").rstrip()
        exponent = match.group(2)
        if (before[-1:].isdigit() or before[-1:] == ".") or abs(float(exponent or 0)) > 12:
            raise ValueError(f"cannot read {text!r}: powers are read of units with exponents up to 12 "
                             "('m/s**2'), not of numbers (write 1e3, not 10**3)")  # fmt: skip


#: What a unit string starts with: its number (a unit alone, "kg", is not a value).
_NUMBER = re.compile(r"\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")

#: Characters no number with a unit has (brackets, separators, quotes, comparisons): refused before pint
#: reads the string, whose parser takes some of them for Python's (``"1 kg[0]"`` would be 0 kg).
_NOT_IN_UNITS = set("[]{}:;,=<>!@#$&|\\'\"?`~")


def _form_fault(text: str) -> str | None:
    """Why ``text`` is not a number followed by its unit (no number first, or characters no unit expression
    has), or None."""
    if not _NUMBER.match(text):
        return "start with the number, then its unit: a unit alone is not a value"
    odd = sorted(set(text) & _NOT_IN_UNITS)
    if odd:
        return f"{' '.join(odd)} is not part of a number with a unit (units are joined by *, / and **)"
    return None


def to_si(value: Any, dimension: str) -> float:
    """Convert a scenario value to a float in the SI unit of ``dimension``.

    Parameters
    ----------
    value : int, float or str
        A plain number (taken as SI) or a string with a unit, e.g. ``"1.4 deg/s"``.
    dimension : str
        A key of :data:`SI_UNITS`.

    Raises
    ------
    ValueError
        With a message that says what is allowed; pydantic turns it into an error located at the field.
    """
    unit = SI_UNITS[dimension]
    shown = unit or "dimensionless"
    if isinstance(value, bool):
        raise ValueError(f"expected a number in {shown} or a string with a unit, got a boolean")
    if isinstance(value, int | float):
        try:
            number = float(value)
        except OverflowError:
            raise ValueError(
                f"expected a number in {shown}; an integer of {len(str(value))} digits is beyond a float"
            ) from None
    elif isinstance(value, str):
        number = _string_to_si(value, dimension)
    else:
        raise ValueError(f"expected a number in {shown} or a string with a unit, got {type(value).__name__}")
    if not math.isfinite(number):
        raise ValueError(f"expected a finite number in {shown}")
    return number


@lru_cache(maxsize=4096)
def _string_to_si(value: str, dimension: str) -> float:
    """:func:`to_si` of a string with a unit, cached: a scenario's strings are read again for every run of
    a campaign (a realistic scenario's 300 of them were 30 ms of each); a refusal raises anew each time."""
    import pint

    unit = SI_UNITS[dimension]
    shown = unit or "dimensionless"
    _check_bounded(value, shown)
    ureg = _registry()
    try:
        fault = _form_fault(value)
        if fault is not None:
            raise ValueError(fault)
        quantity = ureg.Quantity(value.strip())
    except Exception as exc:  # pint's parser raises what Python's tokenizer and its own asserts raise
        said = str(exc) if isinstance(exc, pint.errors.PintError | ValueError) and str(exc) else (
            "not a number followed by units joined by *, / and **")  # fmt: skip
        raise ValueError(
            f"expected a number in {shown} or a string with a unit such as '1 {shown}'; "
            f"cannot read {value!r} ({said})"
        ) from None
    try:
        number = float(quantity.to(unit).magnitude if unit else quantity.to("").magnitude)
    except pint.errors.DimensionalityError:
        dims = dict(quantity.dimensionality) or "dimensionless"
        raise ValueError(
            f"unit of {value!r} is {quantity.units:~} ({dims}), "
            f"which cannot be converted to {shown} ({dimension})"
        ) from None
    return number
