"""Cable-failure conditions of an evaluation (docs/faults.md): ``cable_3:break@2.0``.

A condition is one or more failures joined by ``,``; each is ``cable_K:KIND@TIME``
with KIND ``break``, ``stuck`` or ``weak`` (``weak=FACTOR`` for another share of the upper
current limit than the core's default) and TIME in seconds. ``none`` is the condition
without failures. The condition becomes the robot config's ``faults.scheduled``; the
core checks the cable against the robot and the values against their ranges.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["FAULT_KINDS", "NO_FAULT", "failure_time", "fault_id", "fault_overrides", "parse_fault"]

#: Failure kinds, in the order of the core's ``fault_kind`` codes 1, 2, 3 (0: none).
FAULT_KINDS = ("break", "stuck", "weak")
#: The condition without failures.
NO_FAULT = "none"


def parse_fault(spec: str) -> list[dict[str, Any]]:
    """The ``faults.scheduled`` entries of a condition; ValueError naming the bad part."""
    text = str(spec).strip()
    if text == NO_FAULT:
        return []
    entries = []
    for part in text.split(","):
        part = part.strip()
        where = f"fault {spec!r}: {part!r}"
        cable, colon, rest = part.partition(":")
        kind, at, time = rest.partition("@")
        if not colon or not at:
            raise ValueError(f"{where} is not cable_K:KIND@TIME (e.g. cable_3:break@2.0), or write {NO_FAULT!r}")
        if not cable.startswith("cable_") or not cable[len("cable_") :].isdigit():
            raise ValueError(f"{where}: the cable {cable!r} is not cable_K (an agent name)")
        kind, eq, factor = kind.partition("=")
        if kind not in FAULT_KINDS:
            raise ValueError(f"{where}: unknown kind {kind!r}; use one of {', '.join(FAULT_KINDS)}")
        entry: dict[str, Any] = {"cable": int(cable[len("cable_") :]), "kind": kind, "time": _number(time, where, "time")}
        if eq:
            if kind != "weak":
                raise ValueError(f"{where}: only weak takes a factor (weak=FACTOR)")
            entry["factor"] = _number(factor, where, "factor")
        entries.append(entry)
    return entries


def _number(text: str, where: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{where}: the {what} {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{where}: the {what} {text!r} is not finite")
    return value


def fault_overrides(spec: str) -> dict[str, Any]:
    """Robot-config overrides of a condition (empty for ``none``)."""
    scheduled = parse_fault(spec)
    return {"faults": {"scheduled": scheduled}} if scheduled else {}


def failure_time(spec: str) -> float:
    """When the condition's first failure happens, s (NaN without one)."""
    return min((e["time"] for e in parse_fault(spec)), default=float("nan"))


def fault_id(spec: str) -> str:
    """A file-name-safe tag of a condition ('' for ``none``)."""
    return "" if spec == NO_FAULT else "__f" + "".join(c if c.isalnum() or c in "._" else "-" for c in spec)
