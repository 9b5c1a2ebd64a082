"""Pitch-roll-yaw records: a rotation ↔ its pitch-roll-yaw angles (``O = Rx(pitch) Rz(roll)
Ry(yaw)``, degrees), from 3, 9 or 16 numbers or a JSON record (``matrix``, ``pry_deg``, or an fk
record's frame), one a line in a batch through the engine (:func:`rpy_batch`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError, UsageError
from ..kinematics import matrix_to_pry, pry_to_matrix
from ..kinematics.rpy import GIMBAL_EPS
from ..kinematics.transforms import is_rotation
from .plain import parse_json_line, parse_numbers

CSV_HEADER = ["pitch_deg", "roll_deg", "yaw_deg"] + [f"r{i}{j}" for i in range(1, 4) for j in range(1, 4)]


def convert(vals: list[float], where: str) -> dict[str, Any]:
    if len(vals) == 3:
        R = pry_to_matrix(np.radians(vals))
        return {"pry_deg": vals, "matrix": R}
    M = np.asarray(vals).reshape((3, 3) if len(vals) == 9 else (4, 4))[:3, :3]
    if not is_rotation(M, 1e-6):
        raise UsageError("the matrix is not a proper rotation (within 1e-6)", where=where)
    pry = np.degrees(matrix_to_pry(M))
    lock = bool(np.hypot(M[0, 0], M[0, 2]) <= GIMBAL_EPS)
    return {"matrix": M, "pry_deg": pry, "gimbal_lock": lock}


def record_values(line: str, where: str, frame: str | None = None) -> list[float]:
    s = line.strip()
    if s.startswith("{"):
        obj = parse_json_line(s, where)
        if not isinstance(obj, dict):
            raise InputError("a JSON line must be an object", where=where)
        if isinstance(obj.get("frames"), dict):  # fk output: the --frame one, or its only frame
            frames = obj["frames"]
            if frame is None:
                if len(frames) != 1:
                    names = ", ".join(frames)
                    raise UsageError(f"the fk record has frames {names}: pick one with --frame", where=where)
                frame = next(iter(frames))
            if frame not in frames or not isinstance(frames[frame], dict):
                raise InputError(f"the fk record has no frame {frame!r}", where=where)
            obj = frames[frame]
        if "matrix" in obj:
            vals = np.asarray(obj["matrix"], dtype=float).reshape(-1).tolist()
        elif "pry_deg" in obj:
            vals = [float(v) for v in obj["pry_deg"]]
        else:
            raise UsageError('expected "matrix" or "pry_deg"', where=where)
        if len(vals) not in (3, 9, 16):
            raise UsageError(f"expected 3, 9 or 16 numbers, got {len(vals)}", where=where)
        return vals
    return parse_numbers(s, where, (3, 9, 16))


class LineParser:
    """A batch line (its text: numbers or JSON) → the record's numbers, counted."""

    raw = True

    def __init__(self, frame: str | None, counts: tuple[int, ...]) -> None:
        self.frame, self.counts = frame, counts

    def __call__(self, line: str, where: str) -> list[float]:
        vals = record_values(line, where, self.frame)
        if len(vals) not in self.counts:
            want = " or ".join(map(str, self.counts))
            raise UsageError(f"expected {want} numbers, got {len(vals)}", where=where)
        return vals


def csv_row(_index: int, it: dict[str, Any]) -> list:
    return [*it["pry_deg"], *np.asarray(it["matrix"]).reshape(9)]


def rpy_batch(source: str, frame: str | None, counts: tuple[int, ...], fmt: str, keep_going: bool, jobs) -> int:
    """``rpy --input`` (JSON Lines, JSON or CSV) through the engine; the exit code."""
    from .batch import run_records

    parser = LineParser(frame, counts)

    def compute(ch) -> list[dict[str, Any]]:
        return [convert(v, ch.labels[k]) for k, v in enumerate(ch.values)]

    return run_records(source, parser, compute, fmt, keep_going, jobs, CSV_HEADER, csv_row)


__all__ = ["CSV_HEADER", "LineParser", "convert", "record_values", "rpy_batch"]
