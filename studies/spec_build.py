"""Building a parameter dataclass from a spec's values by key path; the dataclass validates itself.

A dataclass's ValueError or TypeError ("Class.field = v: reason") becomes a
SpecError naming the file and the key path ("x.toml: body.field = v: reason").
Built leniently (with a ``Problems`` collector), each rejected field is
recorded and the dataclass built again without it, so that every bad field
of a table is reported at once.
"""

from __future__ import annotations

import re
import typing
from collections.abc import Mapping
from dataclasses import MISSING, fields, is_dataclass
from typing import Any

from logbalance.studies.spec_errors import Problems, SpecError
from logbalance.studies.spec_reader import unwrap


def rewrite(err: Exception, cls: type, prefix: str, source: str) -> SpecError:
    """A dataclass's "Class.field = v: reason" as "source: prefix.field = v: reason".

    Parameters
    ----------
    err : Exception
        The dataclass's ValueError or TypeError.
    cls : type
        The dataclass.
    prefix : str
        Its key path with a trailing dot ("" at the top level).
    source : str
        The file's name in messages.
    """
    message = str(err)
    head = f"{cls.__name__}."
    if message.startswith(head):
        return SpecError(f"{source}: {prefix}{message[len(head) :]}")
    return SpecError(f"{source}: {prefix.rstrip('.') or 'spec'}: {message}")


def build(
    cls: type,
    prefix: str,
    values: Mapping[str, Any],
    tables: set[str],
    source: str,
    problems: Problems | None = None,
) -> Any:
    """An instance of ``cls`` from the values under key path ``prefix``.

    Parameters
    ----------
    cls : type
        The dataclass.
    prefix : str
        Its key path with a trailing dot ("" at the top level).
    values : mapping
        Values by key path (given fields; the rest take their defaults).
    tables : set of str
        Key paths given as tables (nested dataclasses built from their fields).
    source : str
        The file's name in messages.
    problems : Problems, optional
        None: raise SpecError at the first bad field. Given: record each bad
        field, build without it (its default), and return None only if no
        instance can be built.
    """
    hints = typing.get_type_hints(cls)
    required = {f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING}
    kwargs: dict[str, Any] = {}
    for f in fields(cls):
        path = prefix + f.name
        tp, _ = unwrap(hints[f.name])
        if path in values:
            kwargs[f.name] = values[path]
        elif is_dataclass(tp) and path in tables:
            nested = build(tp, path + ".", values, tables, source, problems)
            if nested is not None:
                kwargs[f.name] = nested
        elif f.name in required:
            err = SpecError(f"{source}: {path}: required, and not given")
            if problems is None:
                raise err
            problems.add_error(err)
            return None
    while True:
        try:
            return cls(**kwargs)
        except (ValueError, TypeError) as err:
            spec_error = rewrite(err, cls, prefix, source)
            if problems is None:
                raise spec_error from None
            problems.add_error(spec_error)
            # Built again without the field named, if it has a default to fall back on.
            named = re.match(rf"{re.escape(cls.__name__)}\.(\w+)", str(err))
            if named is None or named.group(1) not in kwargs or named.group(1) in required:
                return None
            del kwargs[named.group(1)]
