"""The result of a run: named time series with units, a status and a message, saved as Parquet + JSON."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from enum import Enum, StrEnum
from pathlib import Path
from typing import Any

import numpy as np

from .writing import write_file, write_via

__all__ = ["Result", "Status"]

CHANNELS_FILE = "channels.parquet"
METADATA_FILE = "metadata.json"


class Status(StrEnum):
    """How a run ended."""

    COMPLETED = "completed"
    #: the state, a command or a sensor stopped being physical (non-finite, too deep, too energetic)
    DIVERGED = "diverged"
    #: the controller raised; the data up to the sample before is kept
    ERROR = "error"


@dataclass
class Result:
    """Named channels, each (T,) or (T, k), with per-column labels and units.

    Attributes
    ----------
    channels : dict of str to array
        ``t`` (T,) [s] and the others, e.g. ``q`` (T, n), ``contact_force`` (T,) [N].
    labels : dict of str to list of str
        Column names of the 2-D channels (``q`` -> ``["x0", "y0", ...]``).
    units : dict of str to list of str
        One unit per column (a 1-D channel has one).
    status : Status
    message : str
        Why the run ended as it did.
    metadata : dict
        Scenario, strategy, package version, wall time, ...
    controller : object or None
        The controller as the run left it (the copy :func:`~spacecapture.simulate` drove; the object given
        to it is left as it was); None for a result loaded from disk. Neither saved nor compared.
    """

    channels: dict[str, np.ndarray]
    labels: dict[str, list[str]]
    units: dict[str, list[str]]
    status: Status = Status.COMPLETED
    message: str = ""
    metadata: dict[str, Any] = field(default_factory=dict)
    controller: Any = field(default=None, repr=False, compare=False)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.channels[name]
        except KeyError:
            raise KeyError(f"no channel {name!r}; channels: {', '.join(self.channels)}") from None

    @property
    def t(self) -> np.ndarray:
        return self.channels["t"]

    @property
    def success(self) -> bool:
        return self.status is Status.COMPLETED

    def _repr_html_(self) -> str:
        """Status, message, duration and channels, in a notebook."""
        import html

        span = f"{self.t[-1]:g} s" if len(self.t) else "nothing logged"
        rows = "".join(f"<tr><td>{html.escape(k)}</td><td>{v.shape}</td>"
                       f"<td>{html.escape(', '.join(self.units[k]))}</td></tr>"
                       for k, v in self.channels.items())  # fmt: skip
        return (f"<p><b>{html.escape(str(self.metadata.get('strategy', '')))}</b>: {self.status.value} "
                f"({html.escape(self.message)}), {span}</p><table><tr><th>channel</th><th>shape</th>"
                f"<th>units</th></tr>{rows}</table>")  # fmt: skip

    def raise_for_status(self) -> None:
        """Raise :class:`~spacecapture.errors.ControllerError` if the controller raised during the run
        (status ``error``), with its traceback (and, in the process that ran it, the exception itself as
        the cause); nothing for a run that completed or diverged."""
        if self.status is not Status.ERROR:
            return
        from .errors import ControllerError

        error = ControllerError(self.message, str(self.metadata.get("traceback", "")))
        raise error from self.metadata.get("exception")

    def column(self, channel: str, label: str) -> np.ndarray:
        """One column of a 2-D channel by its label, e.g. ``result.column("q", "th1")``."""
        labels = self.labels.get(channel)
        if labels is None:
            raise KeyError(f"channel {channel!r} has no labelled columns")
        if label not in labels:
            raise KeyError(f"channel {channel!r} has no column {label!r}; columns: {', '.join(labels)}")
        return self[channel][:, labels.index(label)]

    def _columns(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for name, values in self.channels.items():
            if values.ndim == 1:
                out[name] = values
            else:
                for j, label in enumerate(self.labels[name]):
                    out[f"{name}[{label}]"] = values[:, j]
        return out

    def to_dataframe(self):
        """A pandas DataFrame with one column per channel entry (``q[x0]``, ``contact_force``, ...)."""
        import pandas as pd

        return pd.DataFrame(self._columns())

    def save(self, folder: str | Path) -> Path:
        """Write ``channels.parquet`` and ``metadata.json`` (status, message, labels, units, metadata)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        table = pa.table(self._columns())
        # never through a link planted at either name; each file appears whole or not at all
        write_via(folder / CHANNELS_FILE, lambda tmp: pq.write_table(table, tmp, compression="zstd"))
        meta = {
            "status": self.status.value,
            "message": self.message,
            "channels": {
                name: {
                    "shape": list(values.shape[1:]),
                    "labels": self.labels.get(name),
                    "units": self.units[name],
                }
                for name, values in self.channels.items()
            },
            "metadata": {k: v for k, v in self.metadata.items() if k != "exception"},  # a live object
        }
        write_file(folder / METADATA_FILE, json.dumps(meta, indent=2, default=_json_default))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> Result:
        """Read a result written by :meth:`save`.

        Raises
        ------
        ScenarioError
            If the folder holds no result, or its files are unreadable, truncated or garbled.
        """
        folder = Path(folder)
        try:
            return cls._read(folder)
        except Exception as exc:  # a missing, truncated or garbled file: one line naming the folder
            from .errors import ScenarioError

            raise ScenarioError(
                f"{folder}: not a readable result ({type(exc).__name__}: {exc}); run it again"
            ) from None

    @classmethod
    def _read(cls, folder: Path) -> Result:
        import pyarrow.parquet as pq

        meta = json.loads((folder / METADATA_FILE).read_text())
        table = pq.read_table(folder / CHANNELS_FILE)
        channels, labels, units = {}, {}, {}
        for name, info in meta["channels"].items():
            if info["labels"] is None:
                channels[name] = table.column(name).to_numpy()
            else:
                labels[name] = info["labels"]
                cols = [table.column(f"{name}[{label}]").to_numpy() for label in info["labels"]]
                channels[name] = np.column_stack(cols) if cols else np.zeros((table.num_rows, 0))
            units[name] = info["units"]
        return cls(channels, labels, units, Status(meta["status"]), meta["message"], meta["metadata"])


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Enum):
        return value.value
    raise TypeError(f"cannot write {type(value).__name__} to JSON")
