"""The engine contract (:mod:`~drcc_torch.sim.engine.chain` says how a run uses it)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Protocol

from drcc_torch.sim.state import RunState

__all__ = ["Engine", "Unavailable", "Stopped", "compiling", "request_stop"]


class Stopped(BaseException):
    """A stop (SIGINT, SIGTERM) requested while an engine compiles: raised out of the compilation, which is
    abandoned before the segment writes anything (:func:`compiling`). A ``BaseException``: no engine's fallback
    takes it for a failure."""


#: how many :func:`compiling` sections are open; whether a stop was requested
_open, _stop = [0], [False]


@contextlib.contextmanager
def compiling() -> Iterator[None]:
    """A section that compiles a segment (seconds to minutes, nothing of the run's written): a stop requested in
    it (:func:`request_stop`) raises :class:`Stopped` at once instead of waiting for the next recorded point."""
    if _stop[0]:
        raise Stopped
    _open[0] += 1
    try:
        yield
    finally:
        _open[0] -= 1


def request_stop(requested: bool = True) -> None:
    """Says a stop was requested (``requested=False``: the run that asked is over); called by a signal handler,
    it raises :class:`Stopped` where a :func:`compiling` section is open."""
    _stop[0] = requested
    if requested and _open[0]:
        raise Stopped


class Unavailable(Exception):
    """An engine cannot run this run's segments (the message says why); raised before it writes anything.
    ``known``: said before in this process (the chain then says it at info level only)."""

    def __init__(self, reason: str, known: bool = False) -> None:
        super().__init__(reason)
        self.known = known


class Engine(Protocol):
    """What the chain needs of an engine (module docstring)."""

    #: ``compiled`` | ``traced`` | ``eager`` (``Rollout.stats`` reports which one ran)
    name: str
    #: the level at which the chain says it gave this engine up (a warning for an engine the user asked for)
    level: int

    def segment(
        self,
        s: RunState,
        points: int,
        every: int,
        last: int,
        recorded: bool,
        rows: dict,
        sums: tuple,
    ) -> RunState: ...
