"""What answers on each serial port: a CM-510/530 in manage mode at 57600 bps, or AX-12 servos
at their usual speeds (1 Mbps, 57600). Probing writes a ``v`` line and a few PING packets: both
harmless to a controller and to servos."""

from __future__ import annotations

from ..errors import BioloidError
from ..servo import transport as T

SERVO_BAUDS = (1_000_000, 57600)
PROBE_IDS = range(1, 26)

CHECKLIST = (
    "nothing answered: is the robot switched on (and its battery charged or the adapter plugged in)? "
    "the cable in the controller's serial jack? the controller in manage mode (MODE until MANAGE "
    "lights)? servos wired straight to a USB2Dynamixel/U2D2 answer at their baud (1 Mbps from the "
    "factory)"
)


def probe(device: str) -> dict:
    """``{"device", "problem", "controller": {name, firmware} | None, "servos": {baud: [ids]}}``."""
    rec: dict = {"device": device, "problem": T.open_problem(device), "controller": None, "servos": {}}
    if rec["problem"]:
        return rec
    from .client import Controller, LinkSettings

    try:
        ctrl = Controller(T.open_transport(device, 57600), device, LinkSettings(timeout_s=0.3))
        try:
            name, version = ctrl.version()
            rec["controller"] = {"name": name, "firmware": version}
        finally:
            ctrl.close()
    except BioloidError:
        pass
    if rec["controller"] is None:
        from ..servo.bus import Bus

        for baud in SERVO_BAUDS:
            try:
                bus = Bus(T.open_transport(device, baud), timeout=0.01, retries=0)
                try:
                    ids = bus.scan(PROBE_IDS)
                finally:
                    bus.close()
            except BioloidError:
                continue
            if ids:
                rec["servos"][str(baud)] = ids
    if rec["controller"] is None and not rec["servos"]:
        rec["problem"] = CHECKLIST
    return rec
