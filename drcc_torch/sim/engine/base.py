"""The engine contract (:mod:`~drcc_torch.sim.engine.chain` says how a run uses it)."""

from __future__ import annotations

from typing import Protocol

from drcc_torch.sim.state import RunState

__all__ = ["Engine", "Unavailable"]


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
