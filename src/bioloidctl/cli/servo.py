"""``bioloidctl servo …``: drive AX-12 servos over Dynamixel Protocol 1.0 (or the simulator)."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any, Optional

import typer
from rich.table import Table

from ..errors import UsageError
from ..model import pose as posemod
from ..records.encode import csv_cell
from ..servo import protocol as P
from ..servo.bus import DEFAULT_TIMEOUT_S, Bus
from ..servo.control_table import AX12, bps_problem, load_to_percent, register, speed_to_rpm, voltage_to_volts
from ..servo.pose import DEFAULT_MOVE_S, checked_goals, safe_move
from ..servo.simulator import Faults, SimBus, serve_pty
from ..servo.transport import DEFAULT_BAUD, open_transport, parse_ids
from . import options as opt
from . import render
from .appkit import App
from .common import (
    InfoFormat,
    emit_json,
    err_console,
    handle_errors,
    open_servo_bus,
    progress_bar,
    serve_until_stopped,
    stdout_console,
    warn,
)

servo_app = App(
    help="Drive AX-12 servos (Dynamixel Protocol 1.0): scan, read, write, poses; or emulate a bus.",
    anywhere={"port": ("--port", "-P")},  # servo --port P scan, or servo scan --port P
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)


class _Ctx:
    port: str | None = None
    baud: int = DEFAULT_BAUD
    timeout: float = DEFAULT_TIMEOUT_S
    retries: int = 2
    fmt: InfoFormat | None = None


@servo_app.callback()
@handle_errors
def _servo(
    ctx: typer.Context,
    port: Optional[str] = typer.Option(
        None, "--port", "-P", help="Serial port or pyserial URL (/dev/ttyUSB0, COM3, loop://), or sim:// (simulator)."
    ),
    baud: int = opt.baud_option(DEFAULT_BAUD),
    timeout_ms: float = typer.Option(DEFAULT_TIMEOUT_S * 1000, "--timeout-ms", help="Status reply timeout."),
    retries: int = typer.Option(2, "--retries", help="Retries after a timeout or a corrupted reply."),
    fmt: Optional[InfoFormat] = render.format_option(),
) -> None:
    import math

    if not (math.isfinite(timeout_ms) and 0 < timeout_ms <= 10_000):
        raise UsageError(f"{timeout_ms:g} is not a reply timeout in (0, 10000] ms", where="--timeout-ms")
    if not 0 <= retries <= 100:
        raise UsageError(f"{retries} is not a number of retries in 0…100", where="--retries")
    c = _Ctx()
    c.port, c.baud, c.timeout, c.retries, c.fmt = port, baud, timeout_ms / 1000.0, retries, fmt
    ctx.obj = c


def _bus(ctx: typer.Context, guard=None) -> Bus:
    """The bus of ``--port``; ``guard`` (:func:`.options.servo_guard`) for a command that moves
    servos: without one the bus sends no goal position and no write that changes a servo."""
    c: _Ctx = ctx.obj
    if not c.port:
        raise UsageError("give the port: bioloidctl servo --port /dev/ttyUSB0 … (or --port sim://)")
    return open_servo_bus(c.port, c.baud, guard, timeout=c.timeout, retries=c.retries)


def _fmt(ctx: typer.Context, fmt: InfoFormat | None) -> InfoFormat:
    """The command's ``--format``, else the group's, else the rule's (:func:`.render.choose`)."""
    return InfoFormat(render.choose(fmt if fmt is not None else ctx.obj.fmt))


FmtOpt = render.format_option()
IdsOpt = typer.Option("1-18", "--ids", "-i", help='Servo ids: "1-18", "1,3,5", "1-6,9".')


def _table(rows: list[dict[str, Any]], cols: list[str]) -> None:
    render.table(cols, [[str(r.get(c, "")) for c in cols] for r in rows], justify="right")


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
    rates = _bauds(bauds) if bauds else [ctx.obj.baud]
    found: dict[int, list[int]] = {}
    bad_replies = 0
    for rate in rates:
        ctx.obj.baud = rate
        bus = _bus(ctx)
        try:
            found[rate] = bus.scan(id_list)
            bad_replies += bus.stats.corrupt
        finally:
            bus.close()
    if bad_replies:
        warn(
            f"{bad_replies} repl{'ies were' if bad_replies > 1 else 'y was'} corrupt or late: servos may be "
            f"missing from the list; scan again, or with a longer --timeout-ms (now {ctx.obj.timeout * 1000:g})"
        )
    all_ids = sorted({i for v in found.values() for i in v})
    if _fmt(ctx, fmt) is InfoFormat.json:
        out: dict[str, Any] = {"ids": all_ids}
        if bauds:
            out["by_baud"] = {str(k): v for k, v in found.items()}
        emit_json(out)
    else:
        for rate, v in found.items():
            stdout_console().print(f"{rate} bps: {len(v)} servo(s): {', '.join(map(str, v)) or '-'}")
    if not all_ids:
        warn(
            f"no servo answered at {', '.join(map(str, rates))} bps: check power, cable, port and baud "
            "(servo doctor tries every AX rate)"
        )
        raise typer.Exit(1)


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
    """Read a register (or all) of several servos: a value for each servo that answers, an error
    for each that does not (exit 1 if any did not)."""
    from ..errors import BioloidError

    regs = list(AX12) if reg == "all" else [register(reg)]
    id_list = parse_ids(ids)
    bus = _bus(ctx)
    rows = []
    failed = []
    for i in id_list:
        row: dict[str, Any] = {"id": i}
        try:
            if reg == "all":
                block = bus.read_block(i, 0, 50)
                for r in regs:
                    row[r.name] = P.value_of(block[r.address : r.address + r.size])
            else:
                row[regs[0].name] = bus.read(i, regs[0])
        except BioloidError as exc:
            row["error"] = exc.message
            failed.append(i)
        rows.append(row)
    if _fmt(ctx, fmt) is InfoFormat.json:
        emit_json({"servos": rows})
    elif reg == "all":  # one row a register, one column a servo (in parts, to fit the terminal)
        render.table(
            ["register", *[f"id {row['id']}" for row in rows]],
            [[r.name, *[str(row.get(r.name, "-")) for row in rows]] for r in regs],
            justify=["left", *["right"] * len(rows)],
            repeat=1,
        )
    else:
        _table(rows, ["id"] + [r.name for r in regs] + (["error"] if failed else []))
    if failed:
        warn(f"no valid reply from id{'s' if len(failed) > 1 else ''} {', '.join(map(str, failed))}")
        raise typer.Exit(1)


def _safe_move(
    bus: Bus, goals: dict[int, int], time_s: float, speed: int | None, torque_on: bool, anyway: bool
) -> dict[str, Any]:
    return safe_move(bus, goals, time_s, speed, torque_on, anyway, warn=warn)


TimeOpt = typer.Option(
    DEFAULT_MOVE_S, "--time", "-t", help="Seconds the move takes from where the servos are (sets each speed)."
)
SpeedOpt = typer.Option(
    None, "--speed", help="One moving speed for all instead of --time (1…1023, 0.111 rpm a unit; 0 = full speed)."
)
TorqueOnOpt = typer.Option(False, "--torque-on", help="Turn the torque on where it is off, then move.")
AnywayOpt = typer.Option(False, "--anyway", help="Send even to servos with the torque off or in an error state.")


def _check_time_speed(time_s: float, speed: int | None) -> None:
    import math

    if not (math.isfinite(time_s) and 0.05 <= time_s <= 60):
        raise UsageError(f"{time_s} must be a number of seconds in [0.05, 60]", where="--time")
    if speed is not None and not 0 <= speed <= 1023:
        raise UsageError(f"{speed} is outside 0…1023", where="--speed")


@servo_app.command("write")
@handle_errors
def write_cmd(
    ctx: typer.Context,
    reg: str = typer.Argument(..., help="Register name or address (goal_position, goal-position, goal, 30, 0x1e …)."),
    value: int = typer.Argument(..., help="Value (register units)."),
    ids: str = typer.Option(..., "--ids", "-i", help="Servo ids."),
    force: bool = typer.Option(
        False,
        "--force",
        help="Send a goal beyond the model's joint limits, or a write that changes what a servo is (its id, baud "
        "rate, angle limits, no torque …), with a warning.",
    ),
    time_s: float = TimeOpt,
    speed: Optional[int] = SpeedOpt,
    torque_on: bool = TorqueOnOpt,
    anyway: bool = AnywayOpt,
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Write a register of several servos (each write checked against the register's range).

    A goal (goal_position, however spelled: goal, position, 30, 0x1e …) is a move: checked against
    the model's joint limits and sent as `servo pose` sends it, from where the servos are in
    --time. A write that changes what a servo is — its id or baud rate (servo set-id and set-baud
    are the safe ways), angle limits that make a wheel or differ from the model's joint limits, a
    torque limit or max torque below 1/5 of full, a status return level below 2, protections weakened
    past their factory values (temperature, voltage limits, return delay), the EEPROM lock, a
    shutdown that no longer cuts the torque on overheating or overload — is refused, saying what it
    would do. --force sends
    either anyway, with a warning.
    """
    from contextlib import nullcontext

    from ..errors import UnsafeWriteError
    from ..servo.guard import register_problem
    from ..servo.pose import goals_within

    id_list = parse_ids(ids)
    r = register(reg)
    if r.name == "present_position" and reg.strip().lower() == "position":
        r = register("goal_position")  # "position" names the goal here, as the pose commands do
    if not r.writable:
        raise UsageError(f"register {r.name} is read-only")
    if not r.minimum <= value <= r.maximum:
        raise UsageError(f"{r.name} = {value} is outside {r.minimum}…{r.maximum}")
    robot = opt.load_model(model, limits)
    guard = opt.servo_guard(robot, force)
    if r.name == "goal_position":
        _check_time_speed(time_s, speed)
        goals = {i: value for i in id_list}
        guard.check_goals(goals, dry=True)  # before the port opens: id, value, degrees, limit
        rec = _safe_move(_bus(ctx, guard), goals, time_s, speed, torque_on, anyway)
        if _fmt(ctx, fmt) is InfoFormat.json:
            emit_json({"register": "goal_position", "value": value, "ids": id_list, **rec})
        else:
            stdout_console().print(f"goal_position = {value} on {len(id_list)} servo(s)")
        return
    problems = [(i, why) for i in id_list if (why := register_problem(i, r, value, guard.limits))]
    if problems:
        rest = [str(i) for i, _ in problems[1:]]
        more = f" (and id{'s' if len(rest) > 1 else ''} {', '.join(rest)} likewise)" if rest else ""
        what = f"{r.name} {value} {problems[0][1]}{more}"
        if not force:
            raise UnsafeWriteError(f"{what}: nothing written (--force writes anyway)")
        warn(f"--force: {what}: written anyway")
    bus = _bus(ctx, guard)
    if r.name == "torque_enable" and value:  # as servo torque on: they drive to their goal registers
        goals_within(bus, id_list, "torque on drives them to their goal registers")
    with bus.guard.permit(r.name) if force else nullcontext():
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
    fill: Optional[str] = typer.Option(
        None, "--fill", help="Also send the ids not given to this pose (init or zero); default: leave them."
    ),
    time_s: float = TimeOpt,
    speed: Optional[int] = SpeedOpt,
    torque_on: bool = TorqueOnOpt,
    anyway: bool = AnywayOpt,
    force: bool = typer.Option(False, "--force", help="Send even if the pose is outside the model's joint limits."),
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Move the servos a pose names, in one SYNC_WRITE of goal and speed, after checking the
    joint limits, the torque and the error bits.

    Only the ids a pose names move: --angles/--positions name theirs, --pose names every motor;
    the others stay where they are unless --fill init|zero. The move starts from the servos'
    present positions and takes --time seconds (default 1 s), never full speed unless --speed 0.
    Out of limits, torque off or an error bit: an error and not one goal on the wire, unless
    --force (limits), --torque-on or --anyway.
    """
    from ..cli.common import parse_id_values

    _check_time_speed(time_s, speed)
    robot = opt.load_model(model, limits)
    if angles is None and positions is None and pose is None:
        raise UsageError("give the pose: --pose init, --angles … or --positions …")
    # --fill is the base the named ids go on top of, as --pose is (--pose already names them all)
    q = opt.single_pose(robot, angles, positions, pose if pose is not None else fill)
    named: set[int] = set(robot.motor_ids) if pose is not None or fill is not None else set()
    for text, what in ((angles, "--angles"), (positions, "--positions")):
        if text:
            named |= set(parse_id_values(text, what))
    guard = opt.servo_guard(robot, force)
    # an angle at its limit whose nearest unit is beyond it goes a unit inside: said, not silent
    goals = checked_goals({m: float(v) for m, v in zip(robot.motor_ids, q) if m in named}, guard.limits, force, warn)
    rec = _safe_move(_bus(ctx, guard), goals, time_s, speed, torque_on, anyway)
    if _fmt(ctx, fmt) is InfoFormat.json:
        emit_json(rec)
    else:
        how = f"in {time_s:g} s" if speed is None else f"at speed {speed}"
        stdout_console().print(f"moving {len(goals)} servo(s) {how} (one SYNC_WRITE, {rec['bytes']} bytes)")


def _done(ctx: typer.Context, fmt: InfoFormat | None, rec: dict[str, Any], said: str) -> None:
    """What a command that sets something did: ``rec`` as JSON, or ``said`` on a terminal."""
    if _fmt(ctx, fmt) is InfoFormat.json:
        emit_json(rec)
    else:
        render.text(said)


def _on_off(value: str) -> bool:
    v = value.lower()
    if v not in ("on", "off"):
        raise UsageError(f"expected on or off, got {value!r}")
    return v == "on"


@servo_app.command("torque")
@handle_errors
def torque_cmd(
    ctx: typer.Context,
    state: str = typer.Argument(..., help="on or off."),
    ids: str = IdsOpt,
    force: bool = typer.Option(False, "--force", help="on: even if a goal register is beyond the joint limits."),
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Torque on or off (one SYNC_WRITE). A servo whose torque comes on drives to its goal
    register: on reads each goal first and refuses if one is beyond the model's joint limits
    (--force turns it on anyway)."""
    on = _on_off(state)
    id_list = parse_ids(ids)
    guard = opt.servo_guard(opt.load_model(model, limits), force) if on else None
    bus = _bus(ctx, guard)
    bus.torque(id_list, on)  # on: each goal register checked first (Bus.torque)
    _done(ctx, fmt, {"torque": "on" if on else "off", "ids": id_list}, f"torque {state.lower()}: ids {ids}")


@servo_app.command("led")
@handle_errors
def led_cmd(
    ctx: typer.Context,
    state: str = typer.Argument(..., help="on or off."),
    ids: str = IdsOpt,
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """LED on or off (one SYNC_WRITE)."""
    on = _on_off(state)
    id_list = parse_ids(ids)
    _bus(ctx).led(id_list, on)
    _done(ctx, fmt, {"led": "on" if on else "off", "ids": id_list}, f"LED {state.lower()}: ids {ids}")


@servo_app.command("compliance")
@handle_errors
def compliance_cmd(
    ctx: typer.Context,
    margin: Optional[int] = typer.Option(None, "--margin", help="CW/CCW compliance margin (0…255)."),
    slope: Optional[int] = typer.Option(None, "--slope", help="CW/CCW compliance slope (2, 4, 8, … 128)."),
    ids: str = IdsOpt,
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Set the compliance margin and/or slope of several servos."""
    if margin is None and slope is None:
        raise UsageError("give --margin and/or --slope")
    id_list = parse_ids(ids)
    _bus(ctx).compliance(id_list, margin, slope)
    rec = {"ids": id_list, "margin": margin, "slope": slope}
    said = ", ".join(f"{k} {v}" for k, v in rec.items() if k != "ids" and v is not None)
    _done(ctx, fmt, rec, f"compliance {said}: ids {ids}")


@servo_app.command("reset")
@handle_errors
def reset_cmd(
    ctx: typer.Context,
    servo_id: int = typer.Argument(..., help="Servo id."),
    yes: bool = typer.Option(False, "--yes", help="Confirm: RESET erases the id (back to 1) and the baud rate."),
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Factory reset of one servo (needs --yes)."""
    if not yes:
        raise UsageError("RESET erases the servo's id and baud rate; add --yes to confirm")
    _bus(ctx).reset(servo_id, confirm=True)
    _done(ctx, fmt, {"reset": servo_id}, f"servo {servo_id} reset to the factory settings (id 1)")


@servo_app.command("doctor")
@handle_errors
def doctor_cmd(
    ctx: typer.Context,
    ids: str = typer.Option("0-253", "--ids", "-i", help="Ids to look for."),
    bauds: str = typer.Option("all", "--bauds", help="all (the nine AX rates) or a list, e.g. 1000000,57600."),
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Find every servo at every AX baud rate (1 M, 500 k, 400 k, 250 k, 200 k, 117 647, 57 600,
    19 200, 9 600), spot ids shared by two servos, read each control table and say what is wrong
    and what to do: model, firmware, baud, id, return delay, angle limits against the model's,
    voltage, temperature, alarm and shutdown settings, torque limit, error bits. Exit 1 when it
    finds a shared id or an error (a bit set, no torque left, wheel mode, bad voltage)."""
    from ..servo import doctor as D
    from ..servo.transport import latency_timer_ms

    id_list = parse_ids(ids)
    c: _Ctx = ctx.obj
    if not c.port:
        raise UsageError("give the port: bioloidctl servo --port /dev/ttyUSB0 doctor (or --port sim://)")
    toss = c.port.startswith("cm510:")
    rates = list(D.SCAN_ORDER) if bauds.strip() == "all" else _bauds(bauds)
    if toss and bauds.strip() == "all":  # the controller drives its bus at 1 Mbps, whatever we ask
        rates = [D.CM510_BAUD]
        warn("through the controller the bus runs at 1 Mbps: servos at other rates need a USB2Dynamixel or U2D2")
    robot = opt.load_model(model, limits)
    lims = robot.limits_by_id()
    if toss:
        latency = 1.0  # relayed at 57600 by the controller: the bus timeout (≥ 40 ms) throughout
    else:  # the default return delay, and a USB adapter's latency timer where it says
        ms = None if c.port.startswith("sim://") else latency_timer_ms(c.port)
        latency = D.RETURN_DELAY_S + (0.002 if ms is None else ms / 1000 + 0.001)

    def open_bus(b: int) -> Bus:
        return Bus(open_transport(c.port, b), timeout=c.timeout, retries=0)

    t0 = time.monotonic()
    last = [0]
    with progress_bar("scanning") as bar:

        def progress(done: int, total: int, b: int) -> None:
            if bar is not None:
                bar(done, total, f"scanning {b} bps")
            elif done % len(id_list) == 0 and done != last[0]:  # a line per rate, off a terminal
                last[0] = done
                err_console.print(f"scanned {len(id_list)} ids at {b} bps", markup=False)

        rep = D.doctor(open_bus, id_list, rates, lims, progress, latency_s=latency, port=c.port)
    n_rates = f"{len(rates)} rate{'s' if len(rates) > 1 else ''}"
    err_console.print(f"scanned {len(id_list)} ids at {n_rates} in {time.monotonic() - t0:.1f} s", markup=False)
    bad = not rep["servos"] or bool(rep["duplicates"])
    bad = bad or any(f["severity"] == "error" for s in rep["servos"] for f in s["findings"])
    if _fmt(ctx, fmt) is InfoFormat.json:
        emit_json(rep)
        if bad:
            raise typer.Exit(1)
        return
    out = stdout_console()
    if rep["servos"]:
        _table(
            [
                {
                    "id": s["id"],
                    "baud": s["baud"],
                    "model": s.get("model_name", "-"),
                    "fw": s.get("firmware", "-"),
                    "V": f"{s['voltage_v']:.1f}" if "voltage_v" in s else "-",
                    "°C": s.get("temperature_c", "-"),
                    "torque": ("on" if s["torque_enable"] else "off") if "torque_enable" in s else "-",
                    "errors": ", ".join(s["errors"]) or "-",
                    "findings": ", ".join(
                        f"{n} {k}{'s' if n > 1 else ''}"
                        for k in ("error", "warning", "note")
                        if (n := sum(_severity(f) == k for f in s["findings"]))
                    )
                    or "-",
                }
                for s in rep["servos"]
            ],
            ["id", "baud", "model", "fw", "V", "°C", "torque", "errors", "findings"],
        )
    for d in rep["duplicates"]:
        out.print(f"duplicate: {d['what']}; {d['fix']}", markup=False, highlight=False)
    for s in rep["servos"]:
        for f in s["findings"]:  # every finding, notes too: the table only counts them
            out.print(f"id {s['id']} {_severity(f)}: {f['what']}; {f['fix']}", markup=False, highlight=False)
    if rep["missing_ids"]:
        out.print(f"not found: ids {', '.join(map(str, rep['missing_ids']))} of the model", markup=False)
    if not rep["servos"] and not rep["duplicates"]:
        warn(f"no servo answered at {', '.join(map(str, rates))} bps: check power, cable and port")
        bad = True
    if bad:
        raise typer.Exit(1)


def _severity(finding: dict[str, str]) -> str:
    """A finding's severity as the table says it ("info" findings are notes)."""
    return "note" if finding["severity"] == "info" else finding["severity"]


def _bauds(text: str) -> list[int]:
    out = []
    for b in text.split(","):
        try:
            v = int(b.strip())
        except ValueError:
            raise UsageError(f"{b!r} is not a baud rate", where="--bauds") from None
        why = bps_problem(v)
        if why:
            raise UsageError(why, where="--bauds")
        out.append(v)
    return out


@servo_app.command("set-id")
@handle_errors
def set_id_cmd(
    ctx: typer.Context,
    old: int = typer.Argument(..., help="The servo's id now."),
    new: int = typer.Argument(..., help="Its new id (0…252; must be free)."),
    yes: bool = typer.Option(False, "--yes", help="Confirm (the id is EEPROM)."),
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Give one servo a new id: refused if no servo or two answer OLD, if NEW is taken, or if the
    servo's torque is on."""
    from ..servo import doctor as D

    if not yes:
        raise UsageError(f"this rewrites servo {old}'s id in EEPROM; add --yes to confirm")
    bus = _bus(ctx)
    try:
        D.set_id(bus, old, new)
    finally:
        bus.close()
    _done(ctx, fmt, {"old_id": old, "id": new}, f"servo {old} is now id {new}")


@servo_app.command("set-baud")
@handle_errors
def set_baud_cmd(
    ctx: typer.Context,
    bps: int = typer.Argument(..., help="The new baud rate (an AX rate: 1000000, 57600, …)."),
    ids: str = typer.Option(..., "--ids", "-i", help="Servos to move (each must answer at --baud now)."),
    yes: bool = typer.Option(False, "--yes", help="Confirm (the baud rate is EEPROM)."),
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Move servos from the bus's --baud to a new rate: refused if one does not answer cleanly, has
    its torque on, or if a servo at the new rate already uses one of the ids."""
    from ..servo import doctor as D

    id_list = parse_ids(ids)
    D.baud_value(bps)
    if not yes:
        raise UsageError(f"this rewrites the baud rate of ids {ids} in EEPROM; add --yes to confirm")
    c: _Ctx = ctx.obj
    bus = _bus(ctx)
    try:
        D.set_baud(bus, lambda: Bus(open_transport(c.port, bps), timeout=c.timeout, retries=0), id_list, bps)
    finally:
        bus.close()
    _done(ctx, fmt, {"ids": id_list, "baud": bps}, f"ids {ids} now talk at {bps} bps (use --baud {bps})")


MONITOR_COLS = [
    "t",
    "id",
    "position",
    "angle_deg",
    "speed_rpm",
    "load_pct",
    "voltage_v",
    "temperature_c",
    "moving",
    "errors",
]


#: the width of each column of the monitor's rows on a terminal
_MONITOR_W = [12, 3, 8, 9, 9, 8, 9, 13, 6, 6]


def _monitor_cell(r: dict[str, Any], c: str) -> str:
    if "error" in r:
        return {"id": str(r["id"]), "errors": r["error"]}.get(c, "-")
    v = r[c]
    return ", ".join(v) or "-" if c == "errors" else ("yes" if v else "") if c == "moving" else str(v)


def _sample(bus: Bus, i: int) -> dict[str, Any]:
    """One servo's state, or its error (a multi-id monitor reports every id it can)."""
    from ..errors import ServoError

    try:
        pkt = bus.transaction(i, P.READ, bytes((36, 11)), 11)
    except ServoError as exc:
        return {"id": i, "error": exc.message}
    b = pkt.params
    return {
        "id": i,
        "position": b[0] | (b[1] << 8),
        "angle_deg": round(float(posemod.deg_from_position(b[0] | (b[1] << 8))), 3),
        "speed_rpm": round(speed_to_rpm(b[2] | (b[3] << 8)), 3),
        "load_pct": round(load_to_percent(b[4] | (b[5] << 8)), 2),
        "voltage_v": voltage_to_volts(b[6]),
        "temperature_c": b[7],
        "moving": bool(b[10]),
        "errors": P.error_messages(pkt.code),
    }


def _alarm(row: dict[str, Any], vmin: float, vmax: float) -> list[str]:
    if "error" in row:
        return ["no reply"]
    out = []
    if row["temperature_c"] >= 60:
        out.append("hot")
    if not vmin <= row["voltage_v"] <= vmax:
        out.append("voltage")
    if abs(row["load_pct"]) >= 80:
        out.append("load")
    out += row["errors"]
    return out


def _live_table(rows: list[dict[str, Any]], vmin: float, vmax: float) -> Table:
    t = Table(show_edge=False, header_style="bold", title="servo monitor (Ctrl-C stops)")
    for c in ["id", "pos", "angle °", "rpm", "load %", "V", "°C", "moving", "alarms"]:
        t.add_column(c, justify="right")
    for r in rows:
        al = _alarm(r, vmin, vmax)
        if "error" in r:
            t.add_row(str(r["id"]), "-", "-", "-", "-", "-", "-", "-", f"[red]{r['error']}[/red]")
            continue

        def col(v: str, flag: bool) -> str:
            return f"[bold red]{v}[/bold red]" if flag else v

        t.add_row(
            str(r["id"]),
            str(r["position"]),
            f"{r['angle_deg']:.1f}",
            f"{r['speed_rpm']:.1f}",
            col(f"{r['load_pct']:.0f}", "load" in al),
            col(f"{r['voltage_v']:.1f}", "voltage" in al),
            col(str(r["temperature_c"]), "hot" in al),
            "yes" if r["moving"] else "",
            col(", ".join(al), bool(al)),
        )
    return t


@servo_app.command("monitor")
@handle_errors
def monitor_cmd(
    ctx: typer.Context,
    ids: str = IdsOpt,
    interval: float = typer.Option(0.5, "--interval", help="Seconds between samples."),
    count: int = typer.Option(0, "--count", "-n", help="Samples to take (0 = until Ctrl-C)."),
    live: bool = typer.Option(False, "--live", help="A table refreshing in place on stderr, alarms in red."),
    csv_path: Optional[Path] = typer.Option(None, "--csv", help="Also log every sample to this CSV file."),
    fmt: Optional[str] = typer.Option(
        None, "--format", help="table or jsonl (default: rows of a table on a terminal, JSON Lines in a pipe or file)."
    ),
) -> None:
    """Position, speed, load, voltage and temperature of several servos: JSON Lines on stdout (rows
    of a table on a terminal), a live table (--live: temperature ≥ 60 °C, voltage outside the
    servo's limits, load ≥ 80 % and error bits in red), a CSV log (--csv, for `servo plot`). A
    servo that does not answer is reported (its row says so) and the others go on."""
    import csv
    import json
    import math

    if not (math.isfinite(interval) and 0.0 <= interval <= 3600):
        raise UsageError(f"{interval} must be seconds in [0, 3600]", where="--interval")
    if count < 0:
        raise UsageError(f"{count} must be ≥ 0", where="--count")
    if fmt not in (None, "table", "jsonl"):
        raise UsageError(f"unknown format {fmt!r}; use table or jsonl", where="--format")
    if fmt is None and ctx.obj.fmt is not None:  # servo --format json|table monitor
        fmt = "jsonl" if ctx.obj.fmt is InfoFormat.json else "table"
    as_table = render.choose(fmt, render.JSONL) == render.TABLE
    bus = _bus(ctx)
    id_list = parse_ids(ids)
    vmin, vmax = 6.0, 14.0
    try:  # the servos' own voltage limits (first that answers)
        for i in id_list:
            try:
                vmin, vmax = bus.read(i, "min_voltage_limit") / 10, bus.read(i, "max_voltage_limit") / 10
                break
            except Exception:
                continue
    finally:
        pass
    fh = None
    writer = None
    if csv_path is not None:
        fh = open(csv_path, "w", newline="", encoding="utf-8")
        writer = csv.writer(fh)
        writer.writerow(MONITOR_COLS)
    rows_out = render.rows(MONITOR_COLS, _MONITOR_W) if as_table and not live else None  # (the header, once open)
    live_ctx = None
    if live:
        from rich.live import Live

        live_ctx = Live(console=err_console, refresh_per_second=8, transient=False)
        live_ctx.start()
    k = 0
    failed = 0
    try:
        while count == 0 or k < count:
            t = time.time()
            rows = [_sample(bus, i) for i in id_list]
            failed += sum("error" in r for r in rows)
            if not live and rows_out is not None:
                clock = time.strftime("%H:%M:%S", time.localtime(t)) + f".{int(t * 1000) % 1000:03d}"
                for r in rows:
                    rows_out([clock, *(_monitor_cell(r, c) for c in MONITOR_COLS[1:])])
            elif not live:
                sys.stdout.write(json.dumps({"t": round(t, 3), "servos": rows}) + "\n")
                sys.stdout.flush()
            else:
                live_ctx.update(_live_table(rows, vmin, vmax))
            if writer is not None:
                for r in rows:
                    writer.writerow(
                        [round(t, 3), r["id"]]
                        + [
                            ("" if "error" in r else (";".join(r[c]) if c == "errors" else csv_cell(r[c])))
                            for c in MONITOR_COLS[2:]
                        ]
                    )
                fh.flush()
            k += 1
            if count == 0 or k < count:
                time.sleep(max(0.0, interval - (time.time() - t)))
    except KeyboardInterrupt:
        pass
    finally:
        if live_ctx is not None:
            live_ctx.stop()
        if fh is not None:
            fh.close()
        bus.close()
    if failed:
        warn(f"{failed} servo readings got no valid reply (see their rows)")
        raise typer.Exit(1)


@servo_app.command("plot")
@handle_errors
def plot_cmd(
    log: Path = typer.Argument(..., help="A CSV log of servo monitor --csv."),
    out: Path = typer.Option(..., "-o", "--out", help="PNG to write."),
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Position, load, temperature and voltage over time, one panel each, a line per servo."""
    from ..servo.plot import plot_log

    plot_log(log, out)
    render.record({"output": str(out), "bytes": out.stat().st_size}, fmt)


IDENTIFY_SETUP = (
    "one servo, nothing else on its horn but a rigid arm of {arm:g} mm with {mass:g} g at its end, free to swing "
    "±90° either side of where it hangs (at --down-deg {down:g}°) and to drop with its torque off"
)


def _identify_format(ctx: typer.Context, fmt: InfoFormat | None) -> InfoFormat:
    """The command's --format, else the group's when given, else a table on a terminal and JSON in a pipe."""
    if fmt is not None:
        return fmt
    parent = ctx.parent
    if parent is not None and parent.get_parameter_source("fmt").name not in ("DEFAULT", "DEFAULT_MAP"):
        return ctx.obj.fmt
    return InfoFormat.table if sys.stdout.isatty() else InfoFormat.json


@servo_app.command("identify")
@handle_errors
def identify_cmd(
    ctx: typer.Context,
    servo_id: Optional[int] = typer.Option(None, "--id", help="The servo on the bench (the only one that moves)."),
    arm_mm: float = typer.Option(..., "--arm-mm", help="The arm's length, axis to the weight (mm)."),
    mass_g: float = typer.Option(..., "--mass-g", help="The weight at the arm's end (g)."),
    arm_mass_g: float = typer.Option(0.0, "--arm-mass-g", help="The arm's own mass (g; a uniform rod)."),
    down_deg: float = typer.Option(0.0, "--down-deg", help="The servo's angle where the arm hangs (0 = position 512)."),
    bench: bool = typer.Option(False, "--bench", help="Confirm the bench is set up: without it nothing moves."),
    supply: Optional[float] = typer.Option(
        None, "--supply", help="The supply during the run (V; default: the servo's own reading)."
    ),
    slopes: str = typer.Option("4,8,16,32", "--slopes", help="Compliance slopes to play every trajectory at."),
    trajectories: str = typer.Option(
        ",".join(("chirp", "lift_drop", "up_down", "sin_sin", "steps")),
        "--trajectories",
        help="Excitation trajectories: chirp (sin t²), lift_drop (torque off), up_down, sin_sin, steps.",
    ),
    duration: float = typer.Option(6.0, "--duration", help="Seconds each trajectory lasts."),
    amplitude_deg: float = typer.Option(90.0, "--amplitude-deg", help="The swing either side of hanging (≤ 90°)."),
    log: Optional[Path] = typer.Option(
        None, "--log", help="Fit logs recorded before (JSON Lines of t, goal, position, slope, supply) instead."
    ),
    record_path: Optional[Path] = typer.Option(
        None, "--record", help="Save the run's logs (JSON Lines, what --log reads) once recorded."
    ),
    out: Path = typer.Option(..., "-o", "--out", help="The parameter file to write (what --actuator takes)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Also plot each log, read against the model (PNG)."),
    actuator: Optional[str] = typer.Option(
        None, "--actuator", help="Start from (and keep the unfitted values of) this parameter file; default built-in."
    ),
    fit_names: str = typer.Option(
        "kt,resistance_ohm,armature_kgm2,coulomb_nm,viscous_nm_s,latency_s", "--fit", help="The parameters to fit."
    ),
    hold_out: Optional[str] = typer.Option(
        None, "--hold-out", help="The log held out, NAME@SLOPE (default sin_sin at the middle slope)."
    ),
    budget: int = typer.Option(3000, "--budget", help="The fit's evaluations (CMA-ES)."),
    population: int = typer.Option(16, "--population", help="CMA-ES candidates a generation (evaluated at once)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the fit (its search and the noise its model reads)."),
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Measure one AX-12A on a bench and fit its parameters: the file sim, walk, walk tune and
    convert take as --actuator.

    The bench: one servo with a rigid arm of --arm-mm carrying --mass-g, free to swing ±90° about
    where it hangs. With --bench it plays excitation trajectories (chirp, lift-and-drop with the
    torque off, up-and-down, a sum of sines, steps) at each --slopes, moving only --id, within the
    model's joint limits, at full speed (moving speed 0); it logs goal and present position at the
    bus's fastest rate, then fits the AX-12A's law (CMA-ES) on every log but one and reports the
    error on the one held out. Without --bench it says what to set up and moves nothing. --log
    fits logs recorded before (--record saves a run's). Ctrl-C: the servo holds where it is, its
    torque goes off once it holds, nothing is written.
    """
    import json as _json
    from datetime import datetime, timezone

    from .. import actuator as A
    from ..fileio import check_writable, write_atomic
    from ..servo import identify as I
    from ..servo.bench import Arm

    arm = Arm(arm_mm, mass_g, arm_mass_g, down_deg).check("--arm-mm/--mass-g/--arm-mass-g/--down-deg")
    names = I.parse_fit(fit_names)
    base = A.AX12A
    if actuator:
        try:
            base = A.load(actuator)
        except UsageError as exc:
            raise UsageError(exc.message, where=f"--actuator {exc.where or actuator}") from None
    if supply is not None:
        A.check_supply(supply)
    if not 2 <= population <= 256:
        raise UsageError(f"{population} must be a population of 2…256", where="--population")
    if not population <= budget <= 1_000_000:
        raise UsageError(f"{budget} must be a number of evaluations of {population}…1000000", where="--budget")
    if seed < 0:
        raise UsageError(f"{seed} must be ≥ 0", where="--seed")
    for path in (out, record_path, plot):
        if path is not None:
            check_writable(path)
    if plot is not None and plot.suffix.lower() != ".png":
        raise UsageError(f"{plot}: the plot is a PNG (.png)", where="--plot")
    fmt_out = _identify_format(ctx, fmt)
    I.fitter()  # the fit's package, before anything moves
    when = datetime.now(timezone.utc).strftime("%Y-%m-%d")
    if log is not None:
        if record_path is not None:
            raise UsageError("--record saves a live run's logs; with --log there is none", where="--record")
        if supply is not None:
            raise UsageError(
                "the logs say their supply (each line's supply); --supply is for a live run", where="--supply"
            )
        logs = I.read_logs(str(log))
        I.choose_held_out(logs, hold_out)
    else:
        if servo_id is None:
            raise UsageError("give the servo on the bench: --id N (or fit logs recorded before: --log FILE)")
        p = I.plan(servo_id, arm, I.parse_slopes(slopes), I.parse_trajectories(trajectories), duration, amplitude_deg)
        setup = IDENTIFY_SETUP.format(arm=arm.arm_mm, mass=arm.mass_g, down=arm.down_deg)
        if not bench:
            raise UsageError(
                f"servo identify moves servo {p.servo_id} for about {p.seconds:.0f} s through ±{p.amplitude_deg:g}° at "
                f"full speed and drops it with its torque off: set up the bench ({setup}), then add --bench"
            )
        if hold_out is not None and hold_out not in [i.label for i in p.items]:
            raise UsageError(
                f"no log {hold_out!r} in the run; its logs: {', '.join(i.label for i in p.items)}", where="--hold-out"
            )
        robot = opt.load_model(model, limits)
        lims = robot.limits_by_id()
        bus = _bus(ctx, opt.servo_guard(robot))  # every goal of the run within the model's limits, on the wire too
        try:
            pre = I.prepare(bus, p, lims)
            if supply is not None and abs(supply - pre.supply_v) > 0.5:
                warn(f"--supply {supply:g} V, but servo {p.servo_id} reads {pre.supply_v:g} V")
            sv = pre.supply_v if supply is None else supply
            base = I.with_registers(base, pre, p.servo_id)
            lo, hi = p.span_deg()
            err_console.print(
                f"identify: servo {p.servo_id} ({setup}); {len(p.items)} trajectories of {p.duration_s:g} s "
                f"({', '.join(dict.fromkeys(i.name for i in p.items))} at slopes "
                f"{', '.join(str(s) for s in dict.fromkeys(i.slope for i in p.items))}) on {sv:g} V: it moves for "
                f"about {p.seconds:.0f} s within {lo:.1f}…{hi:.1f}°, then the fit; Ctrl-C holds it and stops",
                markup=False,
            )
            t0 = time.monotonic()
            from ..servo.clock import REAL

            clock = bus.clock.monotonic  # the bus's time (:mod:`..servo.clock`)
            c0 = clock()
            with progress_bar("recording", p.seconds) as bar:

                def rec_progress(done: float, total: float, what: str) -> None:
                    if bar is not None:
                        bar(min(done, total), total, what)

                logs = I.record(bus, p, lims, sv, rec_progress, pre)
        finally:
            bus.close()
        rate = sum(len(lg.t) for lg in logs) / max(1e-9, sum(float(lg.t[-1]) for lg in logs))
        took = f"{clock() - c0:.1f} s"
        if bus.clock is not REAL:  # a simulated bus on its own clock
            took += f" of the bus's clock, {time.monotonic() - t0:.1f} s here"
        err_console.print(f"recorded {len(logs)} logs in {took}: {rate:.0f} samples a second", markup=False)
        if record_path is not None:
            write_atomic(record_path, I.dumps_logs(logs).encode())
            err_console.print(f"logs saved to {record_path}", markup=False)
    t0 = time.monotonic()
    with progress_bar("fitting", budget) as bar:

        def fit_progress(done: int, total: int, best: float) -> None:
            if bar is not None:
                bar(done, total, f"fitting: {best:.3f}° mean error")

        res = I.fit(logs, arm, base, names, hold_out, budget, population, seed, fit_progress)
    err_console.print(
        f"fitted {len(names)} parameters in {time.monotonic() - t0:.1f} s ({res.evaluations} evaluations): "
        f"held-out {res.held_out} error {res.held_out_mae_deg:.3f}° (training {res.train_mae_deg:.3f}°, "
        f"from {res.start_mae_deg:.3f}°)",
        markup=False,
    )
    rep = I.report(res, logs, arm, base, str(out))
    act = I.identified(res.actuator, names, servo_id, arm, res.held_out, res.held_out_mae_deg, when)
    info = {k: v for k, v in rep.items() if k != "output"}
    info["date"] = when
    if servo_id is not None:
        info["id"] = servo_id
    name = (
        f"AX-12A id {servo_id} (servo identify {when})" if servo_id is not None else f"AX-12A (servo identify {when})"
    )
    act = A.validate(act.with_values(name=name))
    from dataclasses import replace as _replace

    act = _replace(act, info=_json.dumps(info, default=float))
    write_atomic(out, A.dumps(act).encode())
    if plot is not None:
        from ..servo.plot import plot_fit

        plot_fit(logs, res, plot)
        rep["plot"] = str(plot)
    if fmt_out is InfoFormat.json:
        emit_json(rep)
        return
    rows = [
        {"parameter": n, "value": f"{v['value']:.4g}", "unit": v["unit"], "start": f"{v['start']:.4g}"}
        for n, v in rep["fitted"].items()
    ]
    rows += [
        {
            "parameter": f"stall torque at {rep['supply_v']:g} V",
            "value": f"{rep['stall_torque_nm']:.3f}",
            "unit": "N·m",
        },
        {
            "parameter": f"no-load speed at {rep['supply_v']:g} V",
            "value": f"{rep['no_load_speed_deg_s']:.1f}",
            "unit": "°/s",
        },
        {"parameter": f"held-out error ({res.held_out})", "value": f"{res.held_out_mae_deg:.3f}", "unit": "°"},
        {
            "parameter": "training error",
            "value": f"{res.train_mae_deg:.3f}",
            "unit": "°",
            "start": f"{res.start_mae_deg:.3f}",
        },
    ]
    _table(rows, ["parameter", "value", "unit", "start"])
    stdout_console().print(f"wrote {out}", markup=False)


@servo_app.command("emulate")
@handle_errors
def emulate_cmd(
    ids: str = typer.Option("1-18", "--ids", "-i", help="Ids of the simulated servos."),
    baud: int = opt.baud_option(DEFAULT_BAUD, "The servos' baud rate: a client that sets another speed gets no reply."),
    return_delay_us: Optional[float] = typer.Option(
        None, "--return-delay-us", help="Reply delay (default: each servo's Return Delay Time register, 500 µs)."
    ),
    fault: Optional[str] = typer.Option(
        None, "--fault", help="Inject faults: drop=P,corrupt=P,duplicate=P,split=P,late=P,delay=MS[,seed=N]."
    ),
    init: bool = typer.Option(True, "--init/--center", help="Start at the built-in model's init pose (else 512)."),
    duplicate: list[int] = typer.Option([], "--duplicate", help="Add a second servo with this id (repeatable)."),
    preset: list[str] = typer.Option(
        [], "--set", help="ID:REGISTER=VALUE at start, e.g. 5:present_temperature=75, 7:error=32 (repeatable)."
    ),
    bench: Optional[str] = typer.Option(
        None,
        "--bench",
        help="Each servo swings an arm under gravity, the AX-12A's law at the 1 ms tick: arm_mm=…,mass_g=…"
        "[,actuator=FILE,supply=V,arm_mass_g=…,down_deg=…,seed=N].",
    ),
) -> None:
    """Serve a simulated AX-12 bus on a pseudo-terminal until stopped.

    The first line of stdout is the terminal's path: open it as a serial port with any
    Dynamixel client (bioloidctl, DynamixelSDK, pypot). --bench: an identification bench (each
    servo an arm hanging at rest, torque off), what servo identify measures.
    """
    id_list = parse_ids(ids)
    positions: dict[int, int] = {}
    factory = None
    what = "AX-12"
    if bench is not None:
        from ..servo.bench import Bench, BenchServo

        b = Bench.parse(bench)
        factory = lambda i, _pos, clk: BenchServo(i, b, clk)  # noqa: E731
        what = f"AX-12A benches ({b.arm.arm_mm:g} mm, {b.arm.mass_g:g} g, {b.supply_v:g} V, {b.actuator.name}):"
        init = False
    if init:
        from ..model import builtin

        r = builtin()
        positions = {m.id: m.init for m in r.motors}
    from ..servo.transport import parse_presets

    bus = SimBus.with_ids(
        id_list,
        positions,
        duplicates=duplicate,
        presets=parse_presets(preset),
        faults=Faults.parse(fault),
        return_delay_us=return_delay_us,
        baud=baud,
        factory=factory,
    )
    serve_until_stopped(
        lambda ready, stop: serve_pty(bus, ready, stop),
        f"simulating {what} ids {ids} at {baud} bps on {{path}}; Ctrl-C stops",
    )
