"""Encoders of the records the kinematics commands write: one frame pose as a JSON object, a
batch's frames as records, CSV rows and text (cells written as the JSON says them)."""

from __future__ import annotations

from typing import Any

CSV_HEADER = ["pose", "frame", "relative_to", "x_mm", "y_mm", "z_mm", "pitch_deg", "roll_deg", "yaw_deg"] + [
    f"r{i}{j}" for i in range(1, 4) for j in range(1, 4)
]


def frame_record(ref: str, T) -> dict[str, Any]:
    """The JSON object of one frame pose ``T`` (4×4) relative to ``ref``."""
    import numpy as np

    from ..kinematics import matrix_to_pry

    return {"relative_to": ref, "position_mm": T[:3, 3], "pry_deg": np.degrees(matrix_to_pry(T)), "matrix": T}


def fk_records(robot, q, names: list[str] | None, relative_to: str | None):
    """``(frame order, fk result, record(i))`` of poses ``q (N, n)``: what ``fk`` writes."""
    from .. import kinematics

    result = kinematics.fk(robot, q, names, relative_to)
    order = list(result)
    ids = robot.motor_ids

    def record(i: int) -> dict[str, Any]:
        return {
            "frames": {n: frame_record(result[n][0], result[n][1][i]) for n in order},
            "angles_deg": {str(m): float(q[i, j]) for j, m in enumerate(ids)},
        }

    return order, result, record


def csv_rows(q, order, result) -> list[list[Any]]:
    import numpy as np

    from ..kinematics import matrix_to_pry

    rows = []
    for i in range(len(q)):
        for n in order:
            ref, T = result[n][0], result[n][1][i]
            pry = np.degrees(matrix_to_pry(T))
            rows.append([i, n, ref, *T[:3, 3], *pry, *T[:3, :3].reshape(9)])
    return rows


def csv_text(header: list[str], rows: list[list[Any]], with_header: bool = True) -> str:
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if with_header:
        w.writerow(header)
    for r in rows:
        w.writerow([csv_cell(v) for v in r])
    return buf.getvalue()


def csv_cell(v: Any) -> Any:
    """A CSV cell as the JSON says it: floats in full (``repr``), booleans ``true``/``false``,
    ``None`` empty."""
    from .plain import clean

    if isinstance(v, (bool,)) or getattr(getattr(v, "dtype", None), "kind", "") == "b":
        return "true" if v else "false"
    if v is None:
        return ""
    return repr(clean(v)) if _is_float(v) else v


def _is_float(v: Any) -> bool:
    return isinstance(v, float) or getattr(getattr(v, "dtype", None), "kind", "") == "f"
