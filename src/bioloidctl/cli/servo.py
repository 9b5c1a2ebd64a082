"""``bioloidctl servo …``: drive AX-12 servos over Dynamixel Protocol 1.0 (or the simulator)."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path
from typing import Any, Optional

import typer
from rich.table import Table

from ..errors import UsageError
from ..model import pose as posemod
from ..servo import protocol as P
from ..servo.bus import DEFAULT_TIMEOUT_S, Bus
from ..servo.control_table import AX12, load_to_percent, register, speed_to_rpm, voltage_to_volts
from ..servo.pose import checked_goals, send_pose
from ..servo.simulator import Faults, SimBus, serve_pty
from ..servo.transport import DEFAULT_BAUD, latency_warning, open_transport, parse_ids
from . import options as opt
from .common import InfoFormat, emit_json, err_console, handle_errors, stdout_console, warn

servo_app = typer.Typer(
    help="Drive AX-12 servos (Dynamixel Protocol 1.0): scan, read, write, poses; or emulate a bus.",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)


class _Ctx:
    port: str | None = None
    baud: int = DEFAULT_BAUD
    timeout: float = DEFAULT_TIMEOUT_S
    retries: int = 2
    fmt: InfoFormat = InfoFormat.table


@servo_app.callback()
def _servo(
    ctx: typer.Context,
    port: Optional[str] = typer.Option(
        None, "--port", "-P", help="Serial port or pyserial URL (/dev/ttyUSB0, COM3, loop://), or sim:// (simulator)."
    ),
    baud: int = typer.Option(DEFAULT_BAUD, "--baud", "-b", help="Baud rate."),
    timeout_ms: float = typer.Option(DEFAULT_TIMEOUT_S * 1000, "--timeout-ms", help="Status reply timeout."),
    retries: int = typer.Option(2, "--retries", help="Retries after a timeout or a corrupted reply."),
    fmt: InfoFormat = typer.Option(InfoFormat.table, "--format", help="Output format."),
) -> None:
    c = _Ctx()
    c.port, c.baud, c.timeout, c.retries, c.fmt = port, baud, timeout_ms / 1000.0, retries, fmt
    ctx.obj = c


def _bus(ctx: typer.Context) -> Bus:
    c: _Ctx = ctx.obj
    if not c.port:
        raise UsageError("give the port: bioloidctl servo --port /dev/ttyUSB0 … (or --port sim://)")
    if not c.port.startswith("sim://"):
        w = latency_warning(c.port)
        if w:
            warn(w)
    return Bus(open_transport(c.port, c.baud), timeout=c.timeout, retries=c.retries)


def _fmt(ctx: typer.Context, fmt: InfoFormat | None) -> InfoFormat:
    return fmt if fmt is not None else ctx.obj.fmt


FmtOpt = typer.Option(None, "--format", help="Output format (table or json).")
IdsOpt = typer.Option("1-18", "--ids", "-i", help='Servo ids: "1-18", "1,3,5", "1-6,9".')


def _table(rows: list[dict[str, Any]], cols: list[str]) -> None:
    t = Table(show_edge=False, header_style="bold")
    for c in cols:
        t.add_column(c, justify="right")
    for r in rows:
        t.add_row(*[str(r.get(c, "")) for c in cols])
    stdout_console().print(t)


@servo_app.command("scan")
@handle_errors
def scan_cmd(
    ctx: typer.Context,
    ids: str = typer.Option("0-253", "--ids", "-i", help="Id range to ping."),
    bauds: Optional[str] = typer.Option(None, "--bauds", help="Also try these baud rates, e.g. 1000000,57600."),
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Ping every id of a range (optionally at several baud rates) and list those that answer."""
    id_list = parse_ids(ids)
    rates = [int(b) for b in bauds.split(",")] if bauds else [ctx.obj.baud]
    found: dict[int, list[int]] = {}
    for rate in rates:
        ctx.obj.baud = rate
        bus = _bus(ctx)
        try:
            found[rate] = bus.scan(id_list)
        finally:
            bus.close()
    all_ids = sorted({i for v in found.values() for i in v})
    if _fmt(ctx, fmt) is InfoFormat.json:
        out: dict[str, Any] = {"ids": all_ids}
        if bauds:
            out["by_baud"] = {str(k): v for k, v in found.items()}
        emit_json(out)
    else:
        for rate, v in found.items():
            stdout_console().print(f"{rate} bps: {len(v)} servo(s): {', '.join(map(str, v)) or '-'}")


@servo_app.command("ping")
@handle_errors
def ping_cmd(
    ctx: typer.Context, servo_id: int = typer.Argument(..., help="Servo id."), fmt: Optional[InfoFormat] = FmtOpt
) -> None:
    """Ping one servo: its status error bits, or an error if it does not answer."""
    bus = _bus(ctx)
    t = time.perf_counter()
    err = bus.ping(servo_id)
    ms = (time.perf_counter() - t) * 1000
    rec = {"id": servo_id, "error": err, "errors": P.error_messages(err), "round_trip_ms": round(ms, 3)}
    if _fmt(ctx, fmt) is InfoFormat.json:
        emit_json(rec)
    else:
        stdout_console().print(f"id {servo_id}: ok ({ms:.2f} ms)" + (f", {', '.join(rec['errors'])}" if err else ""))


@servo_app.command("read")
@handle_errors
def read_cmd(
    ctx: typer.Context,
    reg: str = typer.Argument(..., help="Register name (goal_position, present_temperature, …; 'all') or address."),
    ids: str = IdsOpt,
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Read a register (or all) of several servos."""
    bus = _bus(ctx)
    regs = list(AX12) if reg == "all" else [register(reg)]
    rows = []
    for i in parse_ids(ids):
        row: dict[str, Any] = {"id": i}
        if reg == "all":
            block = bus.read_block(i, 0, 50)
            for r in regs:
                row[r.name] = P.value_of(block[r.address : r.address + r.size])
        else:
            row[regs[0].name] = bus.read(i, regs[0])
        rows.append(row)
    if _fmt(ctx, fmt) is InfoFormat.json:
        emit_json({"servos": rows})
    else:
        _table(rows, ["id"] + [r.name for r in regs])


@servo_app.command("write")
@handle_errors
def write_cmd(
    ctx: typer.Context,
    reg: str = typer.Argument(..., help="Register name or address."),
    value: int = typer.Argument(..., help="Value (register units)."),
    ids: str = typer.Option(..., "--ids", "-i", help="Servo ids."),
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Write a register of several servos (each write checked against the register's range).

    Writing goal_position this way bypasses the model's joint limits: use `servo pose` for poses.
    """
    r = register(reg)
    id_list = parse_ids(ids)
    bus = _bus(ctx)
    for i in id_list:
        bus.write(i, r, value)
    if _fmt(ctx, fmt) is InfoFormat.json:
        emit_json({"register": r.name, "value": value, "ids": id_list})
    else:
        stdout_console().print(f"{r.name} = {value} on {len(id_list)} servo(s)")


@servo_app.command("pose")
@handle_errors
def pose_cmd(
    ctx: typer.Context,
    pose: Optional[str] = opt.PoseOpt,
    angles: Optional[str] = opt.AnglesOpt,
    positions: Optional[str] = opt.PositionsOpt,
    speed: Optional[int] = typer.Option(None, "--speed", help="Moving speed (0…1023, 0.111 rpm a unit; 0 = max)."),
    force: bool = typer.Option(False, "--force", help="Send even if the pose is outside the model's joint limits."),
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Send a pose to every motor of the model in one SYNC_WRITE, after checking the joint limits.

    Out of limits: an error and not one byte on the wire, unless --force.
    """
    robot = opt.load_model(model, limits)
    q = opt.single_pose(robot, angles, positions, pose)
    if q is None:
        raise UsageError("give the pose: --pose init, --angles … or --positions …")
    lim = robot.limits_deg()
    goals = checked_goals(
        {m: float(v) for m, v in zip(robot.motor_ids, q)},
        {m: (float(lim[j, 0]), float(lim[j, 1])) for j, m in enumerate(robot.motor_ids)},
        force,
    )
    if speed is not None and not 0 <= speed <= 1023:
        raise UsageError(f"--speed {speed} is outside 0…1023")
    bus = _bus(ctx)
    n = send_pose(bus, goals, speed)
    if _fmt(ctx, fmt) is InfoFormat.json:
        emit_json({"positions": {str(k): v for k, v in goals.items()}, "bytes": n})
    else:
        stdout_console().print(f"sent {len(goals)} goal positions in one SYNC_WRITE ({n} bytes)")


def _on_off(value: str) -> bool:
    v = value.lower()
    if v not in ("on", "off"):
        raise UsageError(f"expected on or off, got {value!r}")
    return v == "on"


@servo_app.command("torque")
@handle_errors
def torque_cmd(ctx: typer.Context, state: str = typer.Argument(..., help="on or off."), ids: str = IdsOpt) -> None:
    """Torque on or off (one SYNC_WRITE)."""
    on = _on_off(state)
    _bus(ctx).torque(parse_ids(ids), on)


@servo_app.command("led")
@handle_errors
def led_cmd(ctx: typer.Context, state: str = typer.Argument(..., help="on or off."), ids: str = IdsOpt) -> None:
    """LED on or off (one SYNC_WRITE)."""
    on = _on_off(state)
    _bus(ctx).led(parse_ids(ids), on)


@servo_app.command("compliance")
@handle_errors
def compliance_cmd(
    ctx: typer.Context,
    margin: Optional[int] = typer.Option(None, "--margin", help="CW/CCW compliance margin (0…255)."),
    slope: Optional[int] = typer.Option(None, "--slope", help="CW/CCW compliance slope (2, 4, 8, … 128)."),
    ids: str = IdsOpt,
) -> None:
    """Set the compliance margin and/or slope of several servos."""
    if margin is None and slope is None:
        raise UsageError("give --margin and/or --slope")
    _bus(ctx).compliance(parse_ids(ids), margin, slope)


@servo_app.command("reset")
@handle_errors
def reset_cmd(
    ctx: typer.Context,
    servo_id: int = typer.Argument(..., help="Servo id."),
    yes: bool = typer.Option(False, "--yes", help="Confirm: RESET erases the id (back to 1) and the baud rate."),
) -> None:
    """Factory reset of one servo (needs --yes)."""
    if not yes:
        raise UsageError("RESET erases the servo's id and baud rate; add --yes to confirm")
    _bus(ctx).reset(servo_id, confirm=True)


@servo_app.command("monitor")
@handle_errors
def monitor_cmd(
    ctx: typer.Context,
    ids: str = IdsOpt,
    interval: float = typer.Option(0.5, "--interval", help="Seconds between samples."),
    count: int = typer.Option(0, "--count", "-n", help="Samples to take (0 = until Ctrl-C)."),
) -> None:
    """Position, speed, load, voltage and temperature of several servos, as JSON Lines on stdout."""
    import json

    bus = _bus(ctx)
    id_list = parse_ids(ids)
    k = 0
    while count == 0 or k < count:
        t = time.time()
        rows = []
        for i in id_list:
            s = bus.state(i)
            rows.append(
                {
                    "id": i,
                    "position": s["present_position"],
                    "angle_deg": round(float(posemod.deg_from_position(s["present_position"])), 3),
                    "speed_rpm": round(speed_to_rpm(s["present_speed"]), 3),
                    "load_pct": round(load_to_percent(s["present_load"]), 2),
                    "voltage_v": voltage_to_volts(s["present_voltage"]),
                    "temperature_c": s["present_temperature"],
                    "moving": bool(s["moving"]),
                }
            )
        sys.stdout.write(json.dumps({"t": round(t, 3), "servos": rows}) + "\n")
        sys.stdout.flush()
        k += 1
        if count == 0 or k < count:
            time.sleep(max(0.0, interval - (time.time() - t)))


@servo_app.command("emulate")
@handle_errors
def emulate_cmd(
    ids: str = typer.Option("1-18", "--ids", "-i", help="Ids of the simulated servos."),
    baud: int = typer.Option(DEFAULT_BAUD, "--baud", "-b", help="Nominal baud rate (a pseudo-terminal has none)."),
    return_delay_us: Optional[float] = typer.Option(
        None, "--return-delay-us", help="Reply delay (default: each servo's Return Delay Time register, 500 µs)."
    ),
    fault: Optional[str] = typer.Option(None, "--fault", help="Inject faults: drop=0.01,corrupt=0.01[,seed=N]."),
    init: bool = typer.Option(True, "--init/--center", help="Start at the built-in model's init pose (else 512)."),
) -> None:
    """Serve a simulated AX-12 bus on a pseudo-terminal until stopped.

    The first line of stdout is the terminal's path: open it as a serial port with any
    Dynamixel client (bioloidctl, DynamixelSDK, pypot).
    """
    id_list = parse_ids(ids)
    positions: dict[int, int] = {}
    if init:
        from ..model import builtin

        r = builtin()
        positions = {m.id: m.init for m in r.motors}
    bus = SimBus.with_ids(id_list, positions, faults=Faults.parse(fault), return_delay_us=return_delay_us)
    stop = {"flag": False}

    def _stop(*_: Any) -> None:
        stop["flag"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)

    def ready(path: str) -> None:
        sys.stdout.write(path + "\n")
        sys.stdout.flush()
        err_console.print(f"simulating AX-12 ids {ids} at {baud} bps on {path}; Ctrl-C stops", markup=False)

    serve_pty(bus, ready, lambda: stop["flag"])
