"""A stop asked by a signal, that a long loop cannot miss.

The commands' SIGINT and SIGTERM handler (`ask_stop`) raises KeyboardInterrupt, as Python's
own SIGINT handler does. Python runs a handler between two bytecodes of the main thread,
wherever that thread is, and that can be inside a finalizer or a weakref callback (matplotlib
runs some when it frees a figure): there the KeyboardInterrupt is printed as "Exception ignored
in ..." and lost, and a run asked to stop would go on. So the handler also remembers the
request, and a long loop calls `check()` at its safe points (after each generation of an
evolution), which raises the KeyboardInterrupt again if one was asked and swallowed.
"""

from __future__ import annotations

_asked = False


def ask_stop(signum: int, frame) -> None:
    """The signal handler: remember the request and raise KeyboardInterrupt."""
    global _asked
    _asked = True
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
