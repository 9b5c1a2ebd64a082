"""The one rule of every number bioloidctl writes as JSON, JSON Lines or CSV (:func:`round_float`,
:func:`clean`): a base module, imported by every layer that writes numbers (``records`` for the
commands and the batch writers, ``sim`` and ``servo`` for the files they write), importing nothing
of bioloidctl and no numpy (the start-up fast path uses it)."""

from __future__ import annotations

from typing import Any

#: the one rule of every number written as JSON (what a command prints, the batch writers): a
#: float is written to at most :data:`SIGNIFICANT` significant digits, the shortest text that
#: reads back to it so rounded (457.47760000000005 → 457.4776: a sum's last-bit noise), and a
#: magnitude below :data:`NOISE` is 0 (−3.9e-14 mm → 0: a zero computed as a difference; never
#: −0). 12 digits keep every value stored exactly (a speed rate, a time on the 8 ms grid, a unit
#: in degrees, 149.70703125) and far more than any measure means (1e-9 mm on a metre); from
#: 1e12 on a value is written as it is.
SIGNIFICANT = 12
NOISE = 1e-9
#: 10**k, exact (k ≤ 22), and the decades 1e-9 … 1e12 (the doubles nearest them) that place a
#: value's first digit: comparisons, no log10, so the scalar and the array rule agree bit for bit
POW10 = tuple(float(10**k) for k in range(23))
DECADES = tuple(float(f"1e{k}") for k in range(-9, 13))


def round_float(v: float) -> float:
    """One float by the rule above (:func:`~bioloidctl.records.stream.tidy` is the same on arrays)."""
    import bisect

    a = abs(v)
    if a < NOISE:
        return 0.0
    d = SIGNIFICANT - 1 - (bisect.bisect_right(DECADES, a) - 1 - 9)
    if d < 0 or d >= len(POW10):  # ≥ 1e12 (or NaN, inf): as it is
        return v
    p = POW10[d]
    out = round(v * p) / p
    return 0.0 if out == 0 else out


def clean(x: Any) -> Any:
    """JSON-ready: every float by :func:`round_float` (the rule above), numpy converted to
    Python, recursively; the batch writers (:func:`~bioloidctl.records.stream.tidy`) give the
    same bytes."""
    if isinstance(x, dict):
        return {k: clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean(v) for v in x]
    if isinstance(x, float):
        return round_float(float(x))
    if hasattr(x, "tolist"):  # numpy arrays and scalars
        return clean(x.tolist())
    return x
