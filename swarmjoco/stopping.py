"""A stop asked by a signal, that a long loop cannot miss.

The commands' SIGINT and SIGTERM handler (`ask_stop`) raises KeyboardInterrupt, as Python's
own SIGINT handler does. Python runs a handler between two bytecodes of the main thread,
wherever that thread is, and that can be inside a finalizer or a weakref callback (matplotlib
runs some when it frees a figure): there the KeyboardInterrupt is printed as "Exception ignored
in ..." and lost, and a run asked to stop would go on. So the handler also remembers the
request, and a long loop calls `check()` at its safe points (after each generation of an
evolution), which raises the KeyboardInterrupt again if one was asked and swallowed.

Some work must not be cut in the middle at all: the first import of a compiled module (a
KeyboardInterrupt inside matplotlib's ft2font initialisation becomes "ImportError:
initialization failed", and the half-made module crashes the interpreter as it exits). Such
work runs within `deferred()`: a stop asked there is remembered and raised when it ends.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

_asked = False
_deferring = 0


def ask_stop(signum: int, frame) -> None:
    """The signal handler: remember the request and raise KeyboardInterrupt (unless within
    `deferred()`, which raises it when it ends)."""
    global _asked
    _asked = True
    if not _deferring:
        raise KeyboardInterrupt


def reset() -> None:
    """Forget an earlier request (a command starts with none)."""
    global _asked
    _asked = False


def asked() -> bool:
    """Whether a stop was asked since the last `reset`."""
    return _asked


def check() -> None:
    """Raise KeyboardInterrupt if a stop was asked: one that a finalizer swallowed is not lost."""
    if _asked:
        raise KeyboardInterrupt


@contextmanager
def deferred() -> Iterator[None]:
    """Within, a stop asked by a signal waits: the block finishes, then KeyboardInterrupt is
    raised as it ends (when it ends normally; an exception of its own goes on unchanged)."""
    global _deferring
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
    if not _deferring:
        check()
