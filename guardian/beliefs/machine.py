"""Beliefs as explicit state machines written as tables, in the manner of h11.

A belief (what guardian holds true about its autopilot: who it is, its clock,
its mode, its home, its battery) changes only through a row of its table:

    Transition(state, event, guard, next, action, refuse)

``fire(event, *args)`` takes the first row for (state, event) whose guard holds
(``None`` always holds), moves to ``next``, counts ``refuse`` as a rejection
reason when the row refuses the evidence, and runs ``action``. Guards are
named methods that only look; actions are named methods that change the
belief's data. So the printed table (:func:`render`) is the behaviour, and a
table that leaves some (state, event) pair without a last, unguarded row is
refused when the class is built: no frame can fall through unhandled.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import ClassVar


@dataclass(frozen=True, slots=True)
class Transition:
    state: str
    event: str
    guard: str | None  # a method name returning bool; None: always
    next: str
    action: str | None = None  # a method name run after the move; None: nothing to do
    refuse: str | None = None  # the rejection reason this row counts, or None if it accepts

    def render(self) -> str:
        guard = f" [{self.guard}]" if self.guard else ""
        action = f" / {self.action}" if self.action else ""
        refused = f"  (refused: {self.refuse})" if self.refuse else ""
        return f"{self.state:<11} --{self.event}{guard}--> {self.next}{action}{refused}"


class TableError(ValueError):
    """A belief's table is not total, or names a guard or action its class does not have."""


class Belief:
    """Base of every belief: a state, a table, and a shared counter of rejections by reason.

    Subclasses set ``NAME``, ``INITIAL``, ``EVENTS`` and ``TABLE``. Each change
    worth telling (a new identity, a confirmed reboot, a mode someone else set,
    a moved home, a battery level that jumped) is appended to ``reports`` as a
    JSON-ready dict; the service turns those into log records and STATUSTEXT.
    """

    NAME: ClassVar[str] = "belief"
    INITIAL: ClassVar[str]
    EVENTS: ClassVar[tuple[str, ...]]
    TABLE: ClassVar[tuple[Transition, ...]]
    _rows: ClassVar[dict[tuple[str, str], tuple[Transition, ...]]]

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if "TABLE" not in cls.__dict__:
            return
        rows: dict[tuple[str, str], list[Transition]] = {}
        for row in cls.TABLE:
            if row.event not in cls.EVENTS:
                raise TableError(f"{cls.__name__}: row {row.render()!r} names an unknown event")
            for name in (row.guard, row.action):
                if name is not None and not callable(getattr(cls, name, None)):
                    raise TableError(f"{cls.__name__}: row {row.render()!r} names {name!r}, which the class lacks")
            rows.setdefault((row.state, row.event), []).append(row)
        states = {row.state for row in cls.TABLE} | {row.next for row in cls.TABLE}
        for state in states:
            for event in cls.EVENTS:
                chain = rows.get((state, event))
                if not chain or chain[-1].guard is not None:
                    raise TableError(f"{cls.__name__}: no unguarded last row for {event} in state {state}")
        cls._rows = {key: tuple(chain) for key, chain in rows.items()}

    def __init__(self, rejected: Counter[str] | None = None):
        self.state = self.INITIAL
        self.rejected: Counter[str] = rejected if rejected is not None else Counter()
        self.reports: list[dict] = []

    def fire(self, event: str, *args) -> Transition:
        """Feed one event; returns the row taken (its ``refuse`` says whether the evidence was refused)."""
        for row in self._rows[(self.state, event)]:
            if row.guard is None or getattr(self, row.guard)(*args):
                break
        self.state = row.next
        if row.refuse is not None:
            self.rejected[row.refuse] += 1
        if row.action is not None:
            getattr(self, row.action)(*args)
        return row

    def report(self, what: str, **details) -> None:
        self.reports.append({"kind": "belief", "belief": self.NAME, "what": what, **details})

    def take_reports(self) -> list[dict]:
        out, self.reports = self.reports, []
        return out


def render(belief: type[Belief]) -> str:
    """The table as text: one line per transition, in the order they are tried."""
    lines = [f"{belief.NAME} (starts {belief.INITIAL}; events: {', '.join(belief.EVENTS)})"]
    lines += [f"  {row.render()}" for row in belief.TABLE]
    return "\n".join(lines)


__all__ = ["Belief", "TableError", "Transition", "render"]
