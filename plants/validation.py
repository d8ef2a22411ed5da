"""Field checks shared by the parameter dataclasses, so every one refuses bad values in the same words.

Messages name the class and the field, ``"BodyParams.r = -1.0: must be > 0"``,
which the study spec rewrites to the key path of the TOML file.
"""

from __future__ import annotations

import math
from typing import Literal

Bound = Literal["positive", "nonnegative", "any"]

_BOUND_TEXT = {"positive": "> 0", "nonnegative": ">= 0"}


class InputError(ValueError):
    """Bad input a user can mend: a spec, a path, a study directory, a command-line value.

    The base of the project's user-facing errors (the study spec's, the study
    directory's, the report's). The command line prints such an error in one
    line and exits 2; any other exception is a bug and keeps its traceback.
    Its message names the file and the key (or argument) that is wrong.
    """


def check_real(owner: str, name: str, value: object) -> float:
    """``value`` as a float if it is a finite real number (a bool is not one).

    ``owner`` and ``name`` (the class and the field) name the value in the
    messages: TypeError for a non-number, ValueError for NaN or an infinity,
    both naming ``owner.name``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{owner}.{name} = {value!r}: must be a real number")
    if not math.isfinite(value):
        raise ValueError(f"{owner}.{name} = {value!r}: must be finite")
    return float(value)


def check_fields(obj: object, *names: str, bound: Bound = "positive", optional: bool = False) -> None:
    """Each field of ``obj`` in ``names`` is a finite real number within ``bound``.

    ``bound``: "positive" (> 0), "nonnegative" (>= 0) or "any"; with
    ``optional`` a field may also be None. Errors as ``check_real``'s, naming
    ``Class.field``.
    """
    owner = type(obj).__name__
    for name in names:
        value = getattr(obj, name)
        if value is None and optional:
            continue
        number = check_real(owner, name, value)
        if (bound == "positive" and number <= 0) or (bound == "nonnegative" and number < 0):
            raise ValueError(f"{owner}.{name} = {value!r}: must be {_BOUND_TEXT[bound]}")


def check_choice(obj: object, name: str, choices: tuple[str, ...]) -> None:
    """The field ``name`` of ``obj`` is one of ``choices``; ValueError naming ``Class.name`` if not."""
    value = getattr(obj, name)
    if value not in choices:
        raise ValueError(f"{type(obj).__name__}.{name} = {value!r}: must be one of {', '.join(choices)}")
