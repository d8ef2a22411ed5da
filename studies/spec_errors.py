"""The study spec's error and the collector that gathers every problem of a spec into it.

A spec is checked as a whole: each problem is one line naming the file and
the key path (``"studies/x.toml: body.m1 = -35.0: must be > 0"``), and all of
a file's problems are raised together in one ``SpecError``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

from logbalance.plants.validation import InputError

T = TypeVar("T")

#: The most problems one SpecError lists; the rest are counted.
MAX_LISTED = 20


class SpecError(InputError):
    """A spec that cannot run: one line per problem, each naming the file, the key path and the reason."""


@dataclass
class Problems:
    """The problems found in one spec, in the order found, each once.

    Attributes
    ----------
    lines : list of str
        One line per problem, each naming the file and the key path.
    """

    lines: list[str] = field(default_factory=list)

    def add(self, line: str) -> None:
        """Record one problem (a repeat of a recorded one is dropped).

        Parameters
        ----------
        line : str
            The problem, naming the file and the key path.
        """
        if line not in self.lines:
            self.lines.append(line)

    def add_error(self, err: SpecError) -> None:
        """Record every line of a SpecError.

        Parameters
        ----------
        err : SpecError
            A spec error, one problem per line.
        """
        for line in str(err).splitlines():
            self.add(line)

    def attempt(self, check: Callable[..., T], *args: Any) -> T | None:
        """``check(*args)``, or None with its SpecError recorded.

        Parameters
        ----------
        check : callable
            A check or a builder that raises SpecError.
        *args
            Its arguments.
        """
        try:
            return check(*args)
        except SpecError as err:
            self.add_error(err)
            return None

    def raise_any(self) -> None:
        """Raise one SpecError holding every recorded problem, if there is one."""
        if not self.lines:
            return
        listed = self.lines[:MAX_LISTED]
        rest = len(self.lines) - len(listed)
        if rest:
            listed.append(f"... and {rest} more problems")
        raise SpecError("\n".join(listed))
