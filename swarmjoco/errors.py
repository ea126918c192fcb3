"""Input errors that name the parameters they are about, so that each caller says them its way.

A user of the library passed `out=` and `force=True`; a user of a command typed `--out` and
`--force`. A `ParameterError` is made of text and `Param`s: `str(exc)` says each parameter as
the library's functions name it ("out x.mp4 exists: pass force=True to replace it"), and
`exc.say(words)` with a table parameter -> word says it otherwise (the commands:
`swarmjoco.argv.error_line`, "--out x.mp4 exists: pass --force to replace it").
The parts are the exception's `args`, so it pickles like any exception (a plan's worker
processes, Dask) and an error that wraps another keeps them (`parts`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class Param:
    """A parameter named in an error's text; `value`, if given, is the one the error asks for
    (a switch: Param("force", True) reads "force=True")."""

    name: str
    value: object = None

    def __str__(self) -> str:
        return self.name if self.value is None else f"{self.name}={self.value!r}"


class ParameterError(ValueError):
    """A user-fixable input error whose text names parameters: its args are strings and
    `Param`s, said in order (one string alone is a plain message)."""

    def __str__(self) -> str:
        return self.say({})

    @property
    def names(self) -> tuple[str, ...]:
        """The parameters the error names, in order."""
        return tuple(p.name for p in self.args if isinstance(p, Param))

    def say(self, words: Mapping[str, str]) -> str:
        """The text with each parameter said by `words` (its name -> a word, e.g. its flag);
        a parameter missing from `words` is said as the library names it."""
        return "".join(
            words.get(p.name, str(p)) if isinstance(p, Param) else str(p) for p in self.args
        )


def parts(exc: BaseException) -> tuple:
    """What an error that wraps `exc` puts in its own text: the parts of a ParameterError
    (so that its parameters are still said by the caller's words), else its text."""
    return exc.args if isinstance(exc, ParameterError) else (str(exc),)
