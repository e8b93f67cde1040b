"""The one set of parameter checks: a number is real (Python or NumPy, not a bool), finite, and
in its range.

Every settings dataclass checks its fields with these, raising its own package's error class
(``error=``) with one message form: ``"<name> must be <what>, got <value!r>"``::

    check_number("speed", value, error=TrialConfigError, gt=0)      # finite, > 0
    check_number("pixel_std", value, ge=0)                           # finite, >= 0
    check_number("phi", value, gt=-math.pi / 2, lt=math.pi / 2)      # open interval
    check_int("width", value, ge=16, le=4096)
"""

from __future__ import annotations

import math
import numbers
from typing import Any

#: the largest seed (numpy's generators take any; a seed is a signed 64-bit number beyond);
#: here, with the checks, so that a command checks its seed before it imports the simulator
MAX_SEED = 2**63 - 1


def _bound(v: float) -> str:
    return str(v) if isinstance(v, int) else f"{v:g}"  # an integer bound in full


def _bounds_text(gt: float | None, ge: float | None, lt: float | None, le: float | None) -> str:
    parts = []
    if gt is not None:
        parts.append(f"> {_bound(gt)}")
    if ge is not None:
        parts.append(f">= {_bound(ge)}")
    if lt is not None:
        parts.append(f"< {_bound(lt)}")
    if le is not None:
        parts.append(f"<= {_bound(le)}")
    return (" " + " and ".join(parts)) if parts else ""


def _real(value: Any) -> bool:
    """A real number (Python or NumPy), not a bool."""
    if type(value) is float:  # the common case, without the slower ABC check
        return True
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and type(
        value).__name__ != "bool_"


def _in_bounds(x: float, gt: float | None, ge: float | None, lt: float | None,
               le: float | None) -> bool:
    return ((gt is None or x > gt) and (ge is None or x >= ge)
            and (lt is None or x < lt) and (le is None or x <= le))


def check_number(name: str, value: Any, *, error: type[Exception] = ValueError,
                 gt: float | None = None, ge: float | None = None, lt: float | None = None,
                 le: float | None = None) -> float:
    """``value`` as a float when it is a finite real number within the bounds, else raise
    ``error`` naming ``name``, what it must be, and the value."""
    if (type(value) is float and gt is None and ge is None and lt is None and le is None
            and math.isfinite(value)):
        return value  # the common case (a finite Python float, no bounds), checked at once
    ok = False
    if _real(value):
        try:
            x = float(value)
        except OverflowError:  # an int beyond a float's range (10**400)
            x = math.inf
        ok = math.isfinite(x) and _in_bounds(x, gt, ge, lt, le)
    if not ok:
        raise error(f"{name} must be a finite number{_bounds_text(gt, ge, lt, le)}, "
                    f"got {value!r}")
    return float(value)


def check_int(name: str, value: Any, *, error: type[Exception] = ValueError,
              gt: int | None = None, ge: int | None = None, lt: int | None = None,
              le: int | None = None) -> int:
    """``value`` when it is an integer (not a bool) within the bounds, else raise ``error``."""
    ok = (isinstance(value, numbers.Integral) and _real(value)
          and _in_bounds(int(value), gt, ge, lt, le))
    if not ok:
        raise error(f"{name} must be an integer{_bounds_text(gt, ge, lt, le)}, got {value!r}")
    return int(value)


def check_fields(obj: Any, names: tuple[str, ...] | list[str], *,
                 error: type[Exception] = ValueError, **bounds: float) -> None:
    """:func:`check_number` on each attribute ``names`` of ``obj`` (a settings dataclass)."""
    for name in names:
        check_number(name, getattr(obj, name), error=error, **bounds)
