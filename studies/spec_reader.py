"""Reading a study spec: the TOML file's text, and its tables flattened into values by key path.

``read_spec_text`` decodes the file (a non-UTF-8 byte is named by its line
and column); ``SpecReader.flatten`` walks a table against the dataclass it
maps onto and gathers fixed values, grid axes (lists and ranges) and
distributions by key path. Each key that cannot be read is one problem,
recorded and skipped, so that every problem of a file is found in one pass.

A field typed ``float | tuple[float, ...]`` (one value for every channel, or
one per channel, as ``SensorimotorParams.sensory_delay``) reads

- a number: one value for every channel;
- a list of numbers: one value per channel (a tuple, as a ``tuple`` field reads
  its list; the dataclass checks the count);
- a list holding a list: a grid axis, each element a number or a list of
  per-channel numbers (``[0.0, [0.1, 0.1]]``);
- a range ``{start, stop, step}`` or a distribution: numbers, as a real field.
"""

from __future__ import annotations

import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

from logbalance.studies.scenarios import DISTRIBUTIONS, Distribution, Grid
from logbalance.studies.spec_bounds import ALLOW_LARGE_HINT, MAX_SCENARIOS, range_size
from logbalance.studies.spec_errors import Problems, SpecError
from logbalance.studies.spec_tables import NONE, PRESETS


def read_spec_text(path: Path) -> str:
    """The text of a spec file; SpecError naming the file if unreadable or not UTF-8.

    Parameters
    ----------
    path : pathlib.Path
        The spec file.
    """
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise SpecError(f"{path}: cannot read: {err.strerror or err}") from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw.count(b"\n", 0, err.start) + 1
        column = err.start - (raw.rfind(b"\n", 0, err.start) + 1) + 1
        byte = raw[err.start : err.start + 1].hex()
        raise SpecError(f"{path}: line {line}, column {column}: byte 0x{byte} is not UTF-8") from None


def unwrap(tp: Any) -> tuple[Any, bool]:
    """(type, optional) of a field's annotation: X | None gives (X, True).

    Parameters
    ----------
    tp : type
        A field's resolved annotation.
    """
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0], len(args) < len(typing.get_args(tp))
    return tp, False


def is_channel_union(tp: Any) -> bool:
    """Whether ``tp`` is ``float | tuple[float, ...]``: one number for every channel, or one per channel.

    Parameters
    ----------
    tp : type
        A field's resolved annotation, unwrapped of None (``unwrap``).
    """
    if typing.get_origin(tp) not in (typing.Union, types.UnionType):
        return False
    args = set(typing.get_args(tp))
    return args == {float, tuple[float, ...]}


def _type_name(tp: Any) -> str:
    return {float: "a real number", int: "an integer", bool: "true or false", str: "a string"}.get(
        tp, str(tp)
    )


@dataclass
class SpecReader:
    """What flattening a spec's tables gathers, by key path, and the problems found on the way.

    Attributes
    ----------
    source : str
        The file's name in messages.
    allow_large : bool
        Build a range over MAX_SCENARIOS points rather than refuse it.
    problems : Problems
        Every key that could not be read, one line each.
    fixed : dict
        Values given once, by key path.
    swept : list of Grid or Distribution
        Grid axes and distributions, in the spec's order.
    tables : set of str
        Key paths given as tables.
    """

    source: str
    allow_large: bool = False
    problems: Problems = field(default_factory=Problems)
    fixed: dict[str, Any] = field(default_factory=dict)
    swept: list[Grid | Distribution] = field(default_factory=list)
    tables: set[str] = field(default_factory=set)

    def error(self, path: str, value: Any, reason: str) -> SpecError:
        """A SpecError "source: path = value: reason".

        Parameters
        ----------
        path : str
            The key path.
        value : object
            The value as given.
        reason : str
            What is wrong with it.
        """
        return SpecError(f"{self.source}: {path} = {value!r}: {reason}")

    def scalar(self, tp: Any, optional: bool, value: Any, path: str) -> Any:
        """A value of type ``tp`` (a real number finite), or None for "none" if ``optional``.

        Parameters
        ----------
        tp : type
            float, int, bool or str.
        optional : bool
            Whether "none" (None) is allowed.
        value : object
            The value as given.
        path : str
            Its key path.
        """
        if optional and value == NONE:
            return None
        ok = {
            float: isinstance(value, (int, float)) and not isinstance(value, bool),
            int: isinstance(value, int) and not isinstance(value, bool),
            bool: isinstance(value, bool),
            str: isinstance(value, str),
        }.get(tp)
        if ok is None:
            raise SpecError(f"{self.source}: {path}: a field of type {tp} cannot be set from a spec")
        if not ok:
            hint = f' or "{NONE}"' if optional else ""
            raise self.error(path, value, f"must be {_type_name(tp)}{hint}")
        if tp is float and not math.isfinite(value):
            raise self.error(path, value, "must be a finite real number")
        return float(value) if tp is float else value

    def preset(self, tp: type, optional: bool, value: Any, path: str) -> Any:
        """The preset named ``value`` for a dataclass-valued field (PRESETS), or None for "none".

        Parameters
        ----------
        tp : type
            The field's dataclass.
        optional : bool
            Whether "none" (None) is allowed.
        value : object
            The value as given.
        path : str
            Its key path.
        """
        names = dict(PRESETS.get(tp, {}))
        if optional:
            names[NONE] = None
        if isinstance(value, str) and value in names:
            return names[value]
        choices = ", ".join(f'"{n}"' for n in names)
        alternatives = f" or one of {choices}" if choices else ""
        raise self.error(path, value, f"must be a table of {tp.__name__} fields{alternatives}")

    def grid_range(self, tp: Any, value: dict, path: str) -> Grid:
        """The grid axis of a range {start, stop, step} or {start, stop, num}, stop included.

        Its size is computed first: a range over MAX_SCENARIOS points is
        refused (unless ``allow_large``) without being built.

        Parameters
        ----------
        tp : type
            The field's type (a range needs float).
        value : dict
            The range table.
        path : str
            Its key path.
        """
        keys = set(value)
        if not (
            {"start", "stop"} <= keys
            and len(keys & {"step", "num"}) == 1
            and keys <= {"start", "stop", "step", "num"}
        ):
            raise self.error(path, value, "a range needs start, stop and one of step or num")
        if tp is not float:
            raise self.error(path, value, f"a range needs a real-valued field, not {_type_name(tp)}")
        start = self.scalar(float, False, value["start"], f"{path}.start")
        stop = self.scalar(float, False, value["stop"], f"{path}.stop")
        if "num" in value:
            num = self.scalar(int, False, value["num"], f"{path}.num")
            if num < 1:
                raise self.error(f"{path}.num", num, "must be >= 1")
            step = (stop - start) / (num - 1) if num > 1 else 0.0
        else:
            step = self.scalar(float, False, value["step"], f"{path}.step")
            if not step > 0 or stop < start:
                raise self.error(f"{path}.step", step, "must be > 0 with stop >= start")
            num = range_size(start, stop, step)
        if num > MAX_SCENARIOS and not self.allow_large:
            raise self.error(
                path, value, f"{num:.3g} points is over the limit of {MAX_SCENARIOS:,}; {ALLOW_LARGE_HINT}"
            )
        # Rounded far below the step, so the grid holds 0.05 and 0.0, not 0.05000000000000001 and 1e-17.
        digits = 9 - math.floor(math.log10(step)) if step > 0 else 12
        values = tuple(round(start + k * step, digits) for k in range(num))
        return Grid(path, values, values)

    def distribution(self, tp: Any, value: dict, path: str) -> Distribution:
        """The distribution {dist = ..., parameters} drawn per scenario for a real field.

        Parameters
        ----------
        tp : type
            The field's type (a distribution needs float).
        value : dict
            The distribution table.
        path : str
            Its key path.
        """
        kind = value["dist"]
        if kind not in DISTRIBUTIONS:
            raise self.error(f"{path}.dist", kind, f"must be one of {', '.join(DISTRIBUTIONS)}")
        if tp is not float:
            raise self.error(path, value, f"a distribution needs a real-valued field, not {_type_name(tp)}")
        names = DISTRIBUTIONS[kind]
        extra = set(value) - {"dist", *names}
        missing = [n for n in names if n not in value]
        if extra or missing:
            raise self.error(path, value, f"a {kind} distribution takes exactly {', '.join(names)}")
        params = tuple((n, self.scalar(float, False, value[n], f"{path}.{n}")) for n in names)
        try:
            return Distribution(path, kind, params)
        except ValueError as err:
            raise SpecError(f"{self.source}: {path}.{err}") from None

    def flatten(self, cls: type, table: Mapping[str, Any], prefix: str) -> None:
        """Gather the values of ``table``, the fields of ``cls`` under key path ``prefix``.

        A key that cannot be read is recorded in ``problems`` and skipped.

        Parameters
        ----------
        cls : type
            The dataclass the table maps onto.
        table : mapping
            The table as TOML gives it.
        prefix : str
            Its key path with a trailing dot ("" at the top level).
        """
        hints = typing.get_type_hints(cls)
        names = [f.name for f in fields(cls)]
        for key, value in table.items():
            path = f"{prefix}{key}"
            if key not in names:
                where = prefix.rstrip(".") or "the top level"
                self.problems.add(
                    f"{self.source}: {path}: unknown key; {where} ({cls.__name__}) takes {', '.join(names)}"
                )
                continue
            self.problems.attempt(self._field, *unwrap(hints[key]), value, path)

    def channels(self, value: Any, path: str) -> float | tuple[float, ...]:
        """A value of a ``float | tuple[float, ...]`` field: a number, or a list of numbers as a tuple.

        Parameters
        ----------
        value : object
            The value as given (a number, or a list of numbers).
        path : str
            Its key path.
        """
        if isinstance(value, list):
            if not value:
                raise self.error(path, value, "an empty list gives no channel a value")
            bad = [v for v in value if isinstance(v, bool) or not isinstance(v, (int, float))]
            if bad:
                raise self.error(path, value, "a per-channel value must be a list of real numbers")
            return tuple(self.scalar(float, False, v, path) for v in value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(
                path, value, "must be a real number (every channel) or a list of real numbers (per channel)"
            )
        return self.scalar(float, False, value, path)

    def _channel_field(self, value: Any, path: str) -> None:
        if isinstance(value, list) and any(isinstance(v, list) for v in value):
            self._grid(path, value, [self.channels(v, path) for v in value])
        elif isinstance(value, dict):
            self._field(float, False, value, path)
        else:
            self.fixed[path] = self.channels(value, path)

    def _field(self, tp: Any, optional: bool, value: Any, path: str) -> None:
        if is_channel_union(tp):
            self._channel_field(value, path)
        elif is_dataclass(tp):
            if isinstance(value, dict):
                self.tables.add(path)
                self.flatten(tp, value, path + ".")
            elif isinstance(value, list):
                self._grid(path, value, [self.preset(tp, optional, v, path) for v in value])
            else:
                self.fixed[path] = self.preset(tp, optional, value, path)
        elif typing.get_origin(tp) is tuple:
            elem = typing.get_args(tp)[0]
            if not isinstance(value, list):
                raise self.error(path, value, f"must be a list of {_type_name(elem)}s")
            self.fixed[path] = tuple(self.scalar(elem, False, v, path) for v in value)
        elif isinstance(value, list):
            self._grid(path, value, [self.scalar(tp, optional, v, path) for v in value])
        elif isinstance(value, dict):
            if "dist" in value:
                self.swept.append(self.distribution(tp, value, path))
            elif "start" in value:
                self.swept.append(self.grid_range(tp, value, path))
            else:
                raise self.error(
                    path,
                    value,
                    "a table here must be a distribution {dist = ...} or a range {start, stop, step}",
                )
        else:
            self.fixed[path] = self.scalar(tp, optional, value, path)

    def _grid(self, path: str, written: list, values: list) -> None:
        if not values:
            raise self.error(path, written, "an empty list sweeps nothing")
        # A results column holds one type: values that are not all plain numbers (a preset, "none")
        # are shown as written, as strings.
        plain = all(isinstance(v, (int, float, str, bool)) for v in values)
        labels = values if plain else [str(w) for w in written]
        self.swept.append(Grid(path, tuple(values), tuple(labels)))
