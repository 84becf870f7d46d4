"""Input validation every package shares: one error type that names the bad field, one number check.

FieldError is what a malformed input raises anywhere (a scenario key, a `truth:` or `noise:` field,
a config file key, a solver option, a motor file's column): `field` names it (dotted path),
`reason` says what is wrong with the numbers, `source` (optional) says where it came from (a file,
`file:line`). It is an InputError, so a caller that only cares "bad input" catches that.

number() is the only number check: bool is never a number; a string only with strings=True (RASP
text, YAML's `1e-3`, which YAML 1.1 reads as a string); a value past float range (a 400-digit YAML
integer) is named, not an uncaught OverflowError; NaN and inf are refused.
"""

from __future__ import annotations

import math
import numbers
from typing import Any


class InputError(ValueError):
    """An input (site, geometry, parameter, file) is malformed: NaN, infinite, out of range."""


class FieldError(InputError):
    """An input field is wrong: `field` (dotted path), `reason`, and where it came from (`source`)."""

    def __init__(self, field: str, reason: str, *, source: str = "") -> None:
        super().__init__(f"{source}: {field}: {reason}" if source else f"{field}: {reason}")
        self.field = field
        self.reason = reason
        self.source = source

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across process pools (keyword-only source)
        return (_rebuild, (type(self), self.field, self.reason, self.source))


def _rebuild(cls: type[FieldError], field: str, reason: str, source: str) -> FieldError:
    return cls(field, reason, source=source)


def short_repr(v: Any, limit: int = 40) -> str:
    """repr for an error message, cut short (a 400-digit YAML integer is one value, not a page)."""
    r = repr(v)
    return r if len(r) <= limit else f"{r[:limit]}... ({len(r)} characters)"


def number(
    field: str,
    value: Any,
    *,
    positive: bool = False,
    non_negative: bool = False,
    strings: bool = False,
    source: str = "",
) -> float:
    """value as a finite float, or FieldError(field, reason, source=source)."""
    if isinstance(value, str) and strings:
        try:
            v = float(value)
        except ValueError:
            raise FieldError(field, f"must be a number, got {short_repr(value)}", source=source) from None
    elif isinstance(value, numbers.Real) and not isinstance(value, bool):
        try:
            v = float(value)
        except OverflowError:  # an integer past float range (1e309 written out)
            raise FieldError(field, f"{str(value)[:20]}... is too large for a float", source=source) from None
    else:
        raise FieldError(field, f"must be a number, got {short_repr(value)}", source=source)
    if not math.isfinite(v):
        raise FieldError(field, f"must be finite, got {short_repr(value)}", source=source)
    if positive and v <= 0.0:
        raise FieldError(field, f"must be > 0, got {v}", source=source)
    if non_negative and v < 0.0:
        raise FieldError(field, f"must be >= 0, got {v}", source=source)
    return v


def at_source(exc: InputError, source: str, field: str) -> FieldError:
    """exc as an error of `source` (a file): a FieldError with no source yet keeps its field and
    reason, one already of `source` is returned as is, anything else becomes `field`: its text
    (e.g. a scenario's motor file error, named under the scenario's `motor` key)."""
    if isinstance(exc, FieldError) and exc.source in ("", source):
        return exc if exc.source == source else FieldError(exc.field, exc.reason, source=source)
    return FieldError(field, str(exc), source=source)
