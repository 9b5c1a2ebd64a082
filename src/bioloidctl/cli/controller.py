"""``bioloidctl controller …``: the CM-510/530 as it is wired (57600 bps, manage mode)."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Optional

import typer

from ..errors import InterruptError, UsageError
from . import options as opt
from . import render
from .appkit import App
from .common import InfoFormat, emit_json, err_console, handle_errors, serve_until_stopped, stdout_console, warn

controller_app = App(
    help="The CM-510/530 controller over its serial cable: info, list, upload, download, restore, offsets, play, "
    "stop, pose, read, torque, terminal, emulate.",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)

PORT_HELP = (
    "The controller's serial port (/dev/ttyUSB0, COM3, a `controller emulate` pty, auto); "
    "?eol=cr|lf|crlf&timeout_ms=N&page_wait_ms=N&chunk=N&chunk_wait_ms=N for the link. "
    "Before the command (controller --port P info) or after it."
)
PortOpt = typer.Option(None, "--port", "-P", help=PORT_HELP)


@controller_app.callback()
def _controller(ctx: typer.Context, port: Optional[str] = typer.Option(None, "--port", "-P", help=PORT_HELP)) -> None:
    ctx.obj = port


def _port(ctx: typer.Context, port: str | None) -> str:
    """The port given after the command, or before it (``controller --port P info``)."""
    before = ctx.obj if isinstance(ctx.obj, str) else None
    if port is not None and before is not None and port != before:
        raise UsageError(f"two ports: {before} before the command and {port} after it; give one", where="--port")
    chosen = port if port is not None else before
    if chosen is None:
        raise UsageError(
            "give the controller's port: --port /dev/ttyUSB0 (before or after the command), or --port auto",
            where="--port",
        )
    return chosen


def _open(port: str):
    from ..controller.client import Controller

    return Controller.open(port)


FmtOpt = typer.Option(None, "--format", help="table or json (default: a table on a terminal, JSON in a pipe).")


def _fmt(fmt: Optional[InfoFormat]) -> InfoFormat:
    """``--format`` as given, else a table on a terminal and JSON in a pipe or file (:mod:`.render`)."""
    return InfoFormat(render.choose(fmt))


def _table(cols: list[str], rows: list[list], right: int = 0) -> None:
    """A table on stdout fitted to the terminal (:func:`.render.table`): ``cols`` headers; the
    first ``right`` columns right-aligned."""
    render.table(cols, rows, justify=["right" if k < right else "left" for k in range(len(cols))])


@controller_app.command("info")
@handle_errors
def info_cmd(
    ctx: typer.Context,
    port: Optional[str] = PortOpt,
    fmt: Optional[InfoFormat] = render.format_option(),
) -> None:
    """The controller's name and firmware, the bus speed, each servo's id and model."""
    port = _port(ctx, port)
    ctrl = _open(port)
    try:
        info = ctrl.start()
    finally:
        ctrl.close()
    info["port"] = port
    if render.choose(fmt) == render.JSON:
        emit_json(info)
        return
    con = stdout_console()
    con.print(
        f"{info['name']} firmware {info['firmware']} on {port}; bus {info['bus_bps'] or '?'} bps, "
        f"{len(info['servos'])} servo(s)",
        markup=False,
    )
    for s in info["servos"]:
        con.print(f"  id {s['id']:3d}  model {s['model']:3d}  {s['name']}", markup=False)


@controller_app.command("list")
@handle_errors
def list_cmd(
    ctx: typer.Context,
    port: Optional[str] = PortOpt,
    read_names: bool = typer.Option(
        False, "--names", help="Read the names from the pages with steps now (about 0.1 s a page at 57600 bps)."
    ),
    every: bool = typer.Option(False, "--all", help="Every page, 0-255 (default: those with steps or a name)."),
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """The flash's page table: each page's steps, next and exit (List: one reply, under a second
    at 57600 bps, where a full upload takes 26 s), and its name as last read or written on this
    machine for this controller (upload, download, restore, offsets, list --names: with its age;
    a page that lists other steps or links now gets none), or --names to read them."""
    from ..controller import names as N
    from ..ranges import format_ranges

    port = _port(ctx, port)
    ctrl = _open(port)
    t0 = time.monotonic()
    try:
        name, firmware = ctrl.version()
        rows = ctrl.page_table()
        known = N.load(ctrl.identity())
        got, stale, about = N.names_for(rows, known)
        if all(r.name is not None for r in rows):  # a List that gives names (DARwIn's form)
            got, stale, about, source = {r.page: r.name for r in rows}, [], {}, "list"
        elif read_names:
            want = [r.page for r in rows if r.steps]
            prog, tick = _progress(len(want), "reading names")
            try:
                pages = ctrl.upload(want, tick)
            finally:
                if prog:
                    prog.stop()
            ctrl.remember(pages, "controller list --names")
            got.update({n: N.header(raw)["name"] for n, raw in pages.items()})
            stale = [n for n in stale if n not in pages]
            source, about = "read", {}
        else:
            source = "cache" if got else None
    finally:
        ctrl.close()
    seconds = time.monotonic() - t0
    linked = {x for r in rows if r.steps for x in (r.next, r.exit)}
    free = [r.page for r in rows if r.page and not r.steps and r.page not in linked and not got.get(r.page)]
    shown = [r for r in rows if every or r.steps or got.get(r.page)]
    recs = [{"page": r.page, "name": got.get(r.page), "steps": r.steps, "next": r.next, "exit": r.exit} for r in shown]
    now = time.time()
    names_rec: dict = {"from": source, "stale": stale}
    if about:
        names_rec.update(
            {
                "age_s": round(now - about["newest"], 1),
                "oldest_s": round(now - about["oldest"], 1),
                "by": about["sources"],
            }
        )
    if source == "list":
        note = "names: from List"
    elif source == "read":
        note = f"names: read from the controller now ({sum(1 for r in rows if r.steps)} pages)"
    elif source == "cache":
        age = N.age_text(now - about["newest"])
        older = N.age_text(now - about["oldest"])
        when = f"{age} ago" if age == older else f"{age} to {older} ago"
        note = f"names: as read or written on this machine {when} ({', '.join(about['sources'])})"
    else:
        est = 0.094 * sum(1 for r in rows if r.steps)
        note = f"names: none known on this machine for this controller (--names reads them, about {est:.0f} s)"
    if stale:
        note += f"; page(s) {format_ranges(stale)} list other steps or links since: no name shown (--names reads them)"
    err_console.print(note, markup=False)
    err_console.print(f"free pages: {format_ranges(free) or 'none'}; read in {seconds:.1f} s", markup=False)
    if _fmt(fmt) is InfoFormat.json:
        emit_json(
            {
                "port": port,
                "controller": {"name": name, "firmware": firmware},
                "names": names_rec,
                "pages": recs,
                "free": free,
                "seconds": round(seconds, 2),
            }
        )
        return
    _table(
        ["page", "steps", "next", "exit", "name"],
        [[r["page"], r["steps"], r["next"], r["exit"], "?" if r["name"] is None else r["name"]] for r in recs],
        right=4,
    )


def _progress(total: int, what: str):
    if not sys.stderr.isatty():
        return None, None
    from rich.progress import Progress

    prog = Progress(console=err_console, transient=True)
    prog.start()
    task = prog.add_task(what, total=total)
    return prog, lambda *_: prog.advance(task)


@controller_app.command("upload")
@handle_errors
def upload_cmd(
    ctx: typer.Context,
    port: Optional[str] = PortOpt,
    out: Path = typer.Option(..., "-o", "--out", help="FILE.bin (the CM-510 image) or FILE.mtn (RoboPlus text)."),
    pages: Optional[str] = typer.Option(
        None, "--pages", help="Only these pages: N, 1,3, 30-35, all (default: all; the rest are left empty)."
    ),
    fmt: Optional[InfoFormat] = render.format_option(),
) -> None:
    """Read the motion pages from the controller's flash into a file (.bin keeps page 0, the
    offsets; .mtn is RoboPlus' text, without them)."""
    port = _port(ctx, port)
    from ..controller import flash
    from ..fileio import check_writable, write_atomic
    from ..motion import image as img
    from ..motion import mtn

    want = None if pages is None else flash.parse_pages(pages, allow_zero=True)
    if not mtn.is_image_path(out) and not str(out).lower().endswith(".mtn"):
        raise UsageError("write FILE.bin (the CM-510 image) or FILE.mtn (text)", where=str(out))
    if want is not None and 0 in want and not mtn.is_image_path(out):
        if want == [0]:
            raise UsageError("page 0 (the offsets) is not carried by a text .mtn: write FILE.bin", where="--pages")
        warn("page 0 (the offsets) is not carried by a text .mtn: write FILE.bin to keep it")

    check_writable(out)
    folder = out.parent if str(out.parent) else Path(".")
    if not folder.is_dir():  # before 256 pages are read, not after
        raise UsageError(f"the folder {folder} does not exist: make it first", where=str(out))
    ctrl = _open(port)
    try:
        ctrl.version()
        prog, tick = _progress(len(want or flash.ALL_PAGES), "reading pages")
        try:
            fill = flash.ERASED if want is not None and mtn.is_image_path(out) else None  # not read: not in it
            data = flash.read_image(ctrl, want, tick, fill=fill)
        finally:
            if prog:
                prog.stop()
    finally:
        ctrl.close()
    m = mtn.loads(data, str(out), strict=False)  # (the flash as it is, whatever it holds)
    written = data if mtn.is_image_path(out) else mtn.dumps(m)
    write_atomic(out, written)
    for line in img.bad_page_lines([(k, why) for k, why in m.bad_pages if want is None or k in want]):
        warn(line)
    render.record(
        {
            "port": port,
            "output": str(out),
            "pages_read": len(want or flash.ALL_PAGES),
            "motion_pages": sum(1 for p in m.pages if p.steps),
            "bad_pages": [{"page": k, "why": why} for k, why in m.bad_pages if want is None or k in want],
            "bytes": len(written),
            "format": "cm510" if mtn.is_image_path(out) else "text",
            "image_bytes": img.CM510_BYTES,
        },
        fmt,
    )


def _write_flash(
    ctrl,
    image,
    want: list[int],
    backup: Optional[Path],
    replace: bool,
    source: str,
    check=None,
    lim=None,
    unapplied=False,
) -> dict:
    """:func:`bioloidctl.controller.flash.download` with its messages and progress: the backup
    first, then the pages, read back; on a fault the backup's pages written back (and when that
    fails too, the restore command, with --force when the backup's pages are beyond ``lim``)."""
    from ..controller import flash
    from ..controller.limits import restore_needs_force

    def needs_force(before: bytes) -> bool:
        return lim is not None and restore_needs_force(before, lim, not unapplied)

    err_console.print(
        f"saving what the controller holds to {backup or (str(flash.backup_folder()) + '/')} first", markup=False
    )
    prog, tick = _progress(len(flash.ALL_PAGES) + 2 * len(want), "backup, write, verify")
    try:
        return flash.download(
            ctrl, image, want, backup, tick, replace=replace, source=source, check=check, needs_force=needs_force
        )
    except InterruptError:
        import signal

        signal.signal(signal.SIGINT, signal.SIG_IGN)  # on the way out: another Ctrl-C changes nothing now
        raise
    finally:
        if prog:
            prog.stop()


def _kv(rec: dict) -> None:
    """A record as a two-column table of its keys and values (:func:`.render.table`; lists
    joined, dicts as id=value)."""
    rows = []
    for k, v in rec.items():
        if isinstance(v, dict):
            v = ", ".join(f"{a}={b}" for a, b in v.items())
        elif isinstance(v, list):
            v = ", ".join(str(x) if not isinstance(x, dict) else " ".join(f"{a}={b}" for a, b in x.items()) for x in v)
        rows.append([k, "" if v is None else str(v)])
    render.table(["key", "value"], rows, show_header=False)


UnappliedOpt = typer.Option(
    False,
    "--offsets-unapplied",
    help="Judge each step on its own positions: the controller does not add page 0's offsets to what it plays "
    "(not public; by default each step plus its id's offset must be within the joint limits).",
)


def _offset_check(limits, force: bool, unapplied: bool, where: str, want: list[int]):
    """A ``check(before, image)`` for :func:`bioloidctl.controller.flash.download`: once the flash
    is read, the pages as the flash will hold them checked with the offsets its page 0 will hold
    (the image's when page 0 is among ``want``, else the controller's): the pages written, or every
    page 1…255 when page 0 changes. Nothing with ``unapplied`` or when page 0 holds no offsets."""
    from ..controller.limits import check_download, offsets_of
    from ..motion import image as img

    def check(before: bytes, image: bytes) -> None:
        if unapplied:
            return
        after = b"".join(img.page_bytes(image if n in want else before, n) for n in range(img.CM510_PAGES))
        offs = offsets_of(img.page_bytes(after, 0))
        if not offs:
            return
        changes0 = 0 in want and img.page_bytes(before, 0) != img.page_bytes(after, 0)
        todo = list(range(1, img.CM510_PAGES)) if changes0 else [n for n in want if n]
        check_download(after, todo, limits, force, warn, where=where, offsets=offs)

    return check


BackupOpt = typer.Option(
    None,
    "--backup",
    help="A new file to save what the controller holds first (never an existing one; "
    "default: a new file in ~/.local/state/bioloidctl/backups/).",
)


@controller_app.command("download")
@handle_errors
def download_cmd(
    ctx: typer.Context,
    path: Path = typer.Argument(..., help="A text .mtn, a CM-510 image (.bin) or a CM-5 binary .mtn."),
    port: Optional[str] = PortOpt,
    pages: Optional[str] = typer.Option(
        None, "--pages", help="Write only these pages: N, 1,3, 30-35, all (default: every page with steps)."
    ),
    offsets: bool = typer.Option(False, "--offsets", help="Also write page 0, the calibration offsets (an image's)."),
    backup: Optional[Path] = typer.Option(
        None,
        "--backup",
        help="A new file to save what the controller holds first (never an existing one; "
        "default: a new file in ~/.local/state/bioloidctl/backups/).",
    ),
    replace: bool = typer.Option(
        False, "--replace", help="Write pages that hold motions, or that pages kept link into (refused without)."
    ),
    force: bool = typer.Option(False, "--force", help="Write pages whose steps are beyond the joint limits."),
    unapplied: bool = UnappliedOpt,
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    fmt: Optional[InfoFormat] = render.format_option(),
) -> None:
    """Write motion pages into the controller's flash. Every step of every page to be written
    is checked against the joint limits first (--limits, the mechanism's by default): one beyond
    them and nothing is written, not even the backup read (--force writes anyway). Then the whole
    flash is read and saved to a new backup file (its path is printed); pages that hold motions,
    or that pages kept link into, are refused unless --replace; only the pages named are written;
    each is read back and compared; on any fault (Ctrl-C too) the backup's pages are written back,
    and it says so."""
    port = _port(ctx, port)
    from ..controller import flash
    from ..controller.limits import check_download
    from ..fileio import check_writable

    robot = opt.load_model(model, limits)
    image, m, lost = flash.image_of_file(path)
    # every usage error before any warning: check first
    if pages is None:
        want = [p.number for p in m.pages if p.steps]
    else:
        want = flash.parse_pages(pages, allow_zero=offsets)
    if offsets:
        if m.offsets is None:
            raise UsageError(f"{path} carries no offsets page (only a CM-510 image does)", where="--offsets")
        want = sorted({0, *want})
    skipped = [(k, why) for k, why in m.bad_pages if k not in want and k]
    bad = [(k, why) for k, why in m.bad_pages if k in want]
    if bad:  # a page that fails its checksum is not a motion: never sent to the flash
        k, why = bad[0]
        raise UsageError(
            f"page {k} of {path} is not a motion ({why}){f' (and {len(bad) - 1} more)' if len(bad) > 1 else ''}: "
            "nothing written; name the pages to write with --pages",
            where="--offsets" if k == 0 else "--pages",
        )
    from ..controller.limits import offsets_of
    from ..motion import image as img

    lim = robot.limits_by_id()
    file_offsets = offsets_of(image[: img.PAGE_BYTES]) if 0 in want and not unapplied else None
    check_download(image, want, lim, force, warn, where=str(path), offsets=file_offsets)  # before the port opens
    flash.check_backup(backup, [path])
    check_writable(backup if backup is not None else flash.default_backup_path())
    for line in img.bad_page_lines(skipped, f" in {path}: not sent (the controller's stay as they are)"):
        warn(line)  # a page that fails its checksum is never written: say which
    for why in lost:
        warn(f"not exact: {why}")
    empty = [n for n in want if n and not m.page(n).steps]
    if empty and pages is not None and pages.strip() != "all":
        warn(f"page(s) {','.join(map(str, empty))} of {path} are empty: they are written empty")
    ctrl = _open(port)
    try:
        ctrl.version()
        check = _offset_check(lim, force, unapplied, str(path), want)
        res = _write_flash(ctrl, image, want, backup, replace, "controller download", check, lim, unapplied)
    finally:
        ctrl.close()
    note = f" (replaced {len(res['replaced'])} page(s) that held motions)" if res["replaced"] else ""
    err_console.print(
        f"wrote {len(res['written'])} page(s), {len(res['unchanged'])} already as sent{note}; backup: {res['backup']}",
        markup=False,
    )
    render.record({"port": port, "input": str(path), **res, "verified": True}, fmt)


@controller_app.command("restore")
@handle_errors
def restore_cmd(
    ctx: typer.Context,
    path: Path = typer.Argument(
        ..., help="A backup: a CM-510 image (what download, restore and offsets save first; or upload -o X.bin)."
    ),
    port: Optional[str] = PortOpt,
    backup: Optional[Path] = BackupOpt,
    force: bool = typer.Option(False, "--force", help="Write pages whose steps are beyond the joint limits."),
    unapplied: bool = UnappliedOpt,
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Put a backup back: the whole flash, page 0 (the offsets) included when the backup holds an
    offsets page. As download does: every page checked against the joint limits first, what the
    controller holds now saved to a new backup, only the pages that differ written, each read
    back; on any fault (Ctrl-C too) the pages written are put back as they were. A page of the
    backup whose checksum fails (a leftover, not a motion) is not written: the controller's stays."""
    from ..controller import flash
    from ..controller.limits import check_download
    from ..fileio import check_writable
    from ..motion import mtn
    from ..ranges import format_ranges

    port = _port(ctx, port)
    robot = opt.load_model(model, limits)
    data = mtn.read_bytes(path)
    from ..controller.limits import offsets_of
    from ..motion import image as img

    want, skipped, offsets = flash.restore_plan(data, str(path))
    lim = robot.limits_by_id()
    own = offsets_of(data[: img.PAGE_BYTES]) if offsets and not unapplied else None
    check_download(data, want, lim, force, warn, where=str(path), offsets=own)  # before the port opens
    flash.check_backup(backup, [path])
    check_writable(backup if backup is not None else flash.default_backup_path())
    absent = [sk["page"] for sk in skipped if sk["page"] and sk["why"].startswith("not in it")]
    leftovers = [sk["page"] for sk in skipped if sk["page"] and sk["page"] not in absent]
    if absent:
        warn(f"page(s) {format_ranges(absent)} are not in {path} (a partial upload): the controller's are kept")
    if leftovers:
        warn(
            f"page(s) {format_ranges(leftovers)} of {path} fail their checksum (not motions): the controller's are kept"
        )
    if not offsets:
        warn(f"page 0 of {path} is not restored ({skipped[0]['why']})")
    ctrl = _open(port)
    try:
        ctrl.version()
        check = _offset_check(lim, force, unapplied, str(path), want)
        res = _write_flash(ctrl, data, want, backup, True, "controller restore", check, lim, unapplied)
    finally:
        ctrl.close()
    err_console.print(
        f"restored {path}: wrote {len(res['written'])} page(s), {len(res['unchanged'])} already as in it; "
        f"what the controller held before: {res['backup']}",
        markup=False,
    )
    rec = {"port": port, "input": str(path), **res, "offsets": offsets, "skipped": skipped, "verified": True}
    if _fmt(fmt) is InfoFormat.json:
        emit_json(rec)
    else:
        _kv({k: (format_ranges(v) if k in ("written", "unchanged", "replaced") else v) for k, v in rec.items()})


@controller_app.command("offsets")
@handle_errors
def offsets_cmd(
    ctx: typer.Context,
    port: Optional[str] = PortOpt,
    set_: list[str] = typer.Option(
        [], "--set", help="ID=DEG, comma-separated: set these ids' offsets (degrees; repeatable)."
    ),
    backup: Optional[Path] = BackupOpt,
    force: bool = typer.Option(
        False, "--force", help="Set offsets that put steps of the flash's pages beyond the joint limits."
    ),
    unapplied: bool = UnappliedOpt,
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """The joint offsets in the controller's page 0 (RoboPlus' Motion Offset; page 0 read alone,
    upload 0 512), and with --set, changed as motion offsets changes them in a file (the slave
    step becomes master + offset, in whole position units): the flash saved to a new backup
    first, page 0 written and read back, put back as it was on any fault (as download does)."""
    from ..controller import flash
    from ..controller.client import ControllerError
    from ..fileio import check_writable
    from ..motion import image as img
    from ..motion import offsets as O
    from . import offsets as show_offsets

    port = _port(ctx, port)
    wanted = show_offsets.parse_set(set_) if set_ else {}
    robot = opt.load_model(model, limits)
    if wanted:
        flash.check_backup(backup, [])
        check_writable(backup if backup is not None else flash.default_backup_path())
    elif backup is not None:
        raise UsageError("a backup is saved only when --set changes page 0", where="--backup")
    ctrl = _open(port)
    try:
        ctrl.version()
        page0 = ctrl.upload([0])[0]
        where = f"{port}: page 0"
        off = O.read(page0, where)
        rec: dict = {"port": port, "page0": off.page}
        if wanted:
            units = {i: O.units_of_deg(d) for i, d in wanted.items()}
            new0 = O.with_offsets(page0, units, list(robot.motor_ids), where)  # (checks first)
            show_offsets.units_of(wanted, warn)
            back = O.read(new0)
            if any(back.units(i) != u for i, u in units.items()) or not img.checksum_ok(new0):
                raise ControllerError("page 0 does not read back as set (a bug): nothing written", where=where)

            def build(before: bytes) -> bytes:
                if img.page_bytes(before, 0) != page0:
                    raise ControllerError("page 0 changed while the flash was read: nothing was written", where=where)
                return new0 + before[img.PAGE_BYTES :]

            if new0 == page0:
                err_console.print("page 0 already holds these offsets: nothing written", markup=False)
                res = {"backup": None, "written": []}
            else:
                check = _offset_check(robot.limits_by_id(), force, unapplied, where, [0])
                lim = robot.limits_by_id()
                res = _write_flash(ctrl, build, [0], backup, False, "controller offsets", check, lim, unapplied)
            off = back
            rec = {
                "port": port,
                "backup": res["backup"],
                "written": res["written"],
                "verified": True,
                "page0": off.page,
            }
    finally:
        ctrl.close()
    rec["offsets"] = off.records()
    if _fmt(fmt) is InfoFormat.json:
        emit_json(rec)
        return
    head = f"{port}: page 0 " + ("holds no offsets yet (every offset 0)" if off.page == "empty" else "offsets")
    if wanted and rec["written"]:
        head += f", written and read back (backup: {rec['backup']})"
    show_offsets.show(head, off)


@controller_app.command("play")
@handle_errors
def play_cmd(
    ctx: typer.Context,
    page: int = typer.Argument(..., help="The page to play (1…255)."),
    port: Optional[str] = PortOpt,
    step: Optional[int] = typer.Option(
        None, "--step", help="Play the page from this step (1-based) to its end, once, then stop (no next page)."
    ),
    via: str = typer.Option(
        "auto",
        "--via",
        help="With --step: rplay (the controller's player: the steps sent to its memory with RDownload), poses "
        "(each step sent as a pose, go, at the times ROBOTIS' player starts it), or auto (rplay where the "
        "controller answers RDownload, else poses).",
    ),
    wait: bool = typer.Option(False, "--wait", help="Wait until it ends (Ctrl-C asks it to stop: its exit page)."),
    timeout_s: float = typer.Option(600.0, "--timeout", help="With --wait: give up after this many seconds."),
    torque_on: bool = typer.Option(
        False, "--torque-on", help="--via poses: turn the torque on where it is off (after the first goals are set)."
    ),
    force: bool = typer.Option(False, "--force", help="Play even if the pages reached are beyond the joint limits."),
    unapplied: bool = UnappliedOpt,
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    fmt: Optional[InfoFormat] = render.format_option(),
) -> None:
    """Play a page from the controller's flash (its own player, its own links). First the page
    and every page its next and exit links reach are read back and checked against the joint
    limits (--limits, the mechanism's by default): one step beyond them, or an empty page, and
    nothing plays (--force plays beyond the limits).

    --step K plays its steps K… once: the protocol has no play from a step, so the page cut to
    them (repeat 1, no next or exit page) goes to the controller's memory (RDownload) and its
    player plays it (rplay; the flash is not written); a controller that does not answer
    RDownload gets them as poses (go) at the player's times instead. The output says which."""
    import math

    from ..controller import manage
    from ..controller.client import ControllerError
    from ..controller.limits import check_play

    port = _port(ctx, port)
    if not 1 <= page <= 255:
        raise UsageError(f"page {page} is outside 1…255", where="PAGE")
    if via not in ("auto", "rplay", "poses"):
        raise UsageError(f"{via!r}: use auto, rplay or poses", where="--via")
    if step is None and via != "auto":
        raise UsageError("--via chooses how --step plays: give --step K", where="--via")
    if step is not None and not 1 <= step <= 7:
        raise UsageError(f"{step} is not a step (a page holds steps 1…7)", where="--step")
    if not (math.isfinite(timeout_s) and timeout_s > 0):
        raise UsageError(f"{timeout_s:g} must be a number of seconds > 0", where="--timeout")
    robot = opt.load_model(model, limits)
    _seconds(timeout_s, "--timeout", 0.1, 86_400)  # before the robot moves, not after
    ctrl = _open(port)
    try:
        ctrl.version()
        pages = check_play(ctrl.upload, page, robot.limits_by_id(), force, warn, where=port, offsets=not unapplied)
        how = None
        if step is not None:
            cut = manage.from_step(pages[page], step)
            how = "poses" if via == "poses" else None
            if how is None:
                took = ctrl.rdownload(cut)
                if took is False:
                    raise ControllerError("RDownload: the controller answers FAILURE for the page: nothing played")
                if took is None:
                    if via == "rplay":
                        raise ControllerError(
                            "the controller does not answer RDownload (no READY): nothing played; --via poses "
                            "sends the steps as poses",
                            where=port,
                        )
                    ctrl.version()  # it still answers: only the command is missing
                    how = "poses"
                else:
                    how = "rplay"
            if how == "poses":
                why = "as asked" if via == "poses" else "the controller does not answer RDownload"
                err_console.print(
                    f"playing page {page} from step {step} as poses ({why}): each step a go at the player's times; "
                    "the controller sets each move's speed",
                    markup=False,
                )
                from ..controller.limits import played_offsets

                guard = opt.servo_guard(robot, force)
                offs = played_offsets(ctrl.upload, unapplied)
                rec = manage.play_as_poses(
                    ctrl,
                    cut,
                    page,
                    guard,
                    list(robot.motor_ids),
                    torque_on,
                    warn,
                    progress=lambda k, _n: err_console.print(f"page {page} step {k}", markup=False),
                    first=step,
                    offsets=offs,
                )
                added = {"offsets_added": {str(i): offs[i] for i in sorted(offs)}}
                render.record(
                    {"port": port, "page": page, "step": step, "via": "poses", "playing": False, **added, **rec}, fmt
                )
                return
            ctrl.rplay(page)
            err_console.print(
                f"playing page {page} from step {step} (rplay: the controller's player, the steps from its memory)",
                markup=False,
            )
        else:
            ctrl.play(page)
            err_console.print(f"playing page {page}", markup=False)
        head = {"port": port, "page": page} | ({"step": step, "via": how} if step is not None else {})
        if not wait:
            render.record({**head, "playing": True}, fmt)
            return
        shift = (step or 1) - 1  # rplay's steps count from the first one sent
        t0 = time.monotonic()
        last = None
        try:
            while True:
                now = ctrl.playing()
                if now is None:
                    break
                if now != last:
                    err_console.print(f"page {now[0]} step {now[1] + 1 + shift}", markup=False)
                    last = now
                if time.monotonic() - t0 > timeout_s:
                    ctrl.stop()
                    raise UsageError(f"still playing after {timeout_s:g} s: asked it to stop", where="--timeout")
                time.sleep(0.1)
        except KeyboardInterrupt:
            ctrl.stop()
            err_console.print("asked the controller to stop (it finishes through the exit page)", markup=False)
            raise typer.Exit(130) from None
        render.record({**head, "playing": False, "seconds": round(time.monotonic() - t0, 2)}, fmt)
    finally:
        ctrl.close()


@controller_app.command("stop")
@handle_errors
def stop_cmd(
    ctx: typer.Context,
    port: Optional[str] = PortOpt,
    now: bool = typer.Option(False, "--now", help="Break at once (no exit page: the robot may be left off balance)."),
    fmt: Optional[InfoFormat] = render.format_option(),
) -> None:
    """Ask the playing page to stop (through its exit page), or --now to break off."""
    port = _port(ctx, port)
    ctrl = _open(port)
    try:
        ctrl.version()
        (ctrl.brake if now else ctrl.stop)()
    finally:
        ctrl.close()
    render.record({"port": port, "stopped": True, "break": now}, fmt)


def _ids_of(text: Optional[str]) -> Optional[list[int]]:
    """``--ids`` of a manage-mode command: ids 0…25 (what ``Get`` shows), None when not given."""
    if text is None:
        return None
    from ..ranges import int_ranges

    ids = int_ranges(text, "an id", "--ids")
    bad = [i for i in ids if not 0 <= i <= 25]
    if bad:
        raise UsageError(f"id {bad[0]} is outside 0…25 (the ids the controller's Get shows)", where="--ids")
    return ids


@controller_app.command("pose")
@handle_errors
def pose_cmd(
    ctx: typer.Context,
    port: Optional[str] = PortOpt,
    pose: Optional[str] = opt.PoseOpt,
    angles: Optional[str] = opt.AnglesOpt,
    positions: Optional[str] = opt.PositionsOpt,
    page: Optional[int] = typer.Option(None, "--page", help="With --step: a step of this page of the flash."),
    step: Optional[int] = typer.Option(None, "--step", help="With --page: the step (1-based) whose pose to take."),
    torque_on: bool = typer.Option(
        False, "--torque-on", help="Turn the torque on where it is off (after the goals are set), then move."
    ),
    anyway: bool = typer.Option(False, "--anyway", help="Send even to servos with the torque off (they do not move)."),
    force: bool = typer.Option(False, "--force", help="Send even if the pose is outside the model's joint limits."),
    unapplied: bool = typer.Option(
        False,
        "--offsets-unapplied",
        help="With --page/--step: send the step's own positions (by default page 0's offsets are added, as the "
        "player is assumed to add them, and the sum is checked).",
    ),
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Move the servos to a pose through the controller in manage mode (go; no toss mode): --pose
    init, --angles/--positions, or --page N --step K (a step of the flash, as RoboPlus steps
    through a page; page 0's offsets added, as play judges and the player is assumed to drive
    it: --offsets-unapplied sends the step's own positions). Only the ids a pose names move
    (--pose names every motor, a step the ids it drives): go sets every id's goal, so the others
    get theirs again (read with Get first). The pose is checked against the joint limits, and
    the torque of each id named, as servo pose checks them; an id not named whose torque is off
    (Get shows no goal for it) stops the move. The controller sets each servo's speed for a go
    (DARwIn's emulator: about 1.8 s for a move beyond 9.4° on an AX-12)."""
    from ..controller import manage
    from ..servo.pose import checked_goals
    from .common import parse_id_values

    port = _port(ctx, port)
    robot = opt.load_model(model, limits)
    guard = opt.servo_guard(robot, force)
    from_page = page is not None or step is not None
    if from_page and (page is None or step is None):
        raise UsageError(
            "a step of the flash is --page N --step K (both)", where="--page" if page is None else "--step"
        )
    if from_page and (pose is not None or angles is not None or positions is not None):
        raise UsageError("give the pose one way: --page N --step K, or --pose/--angles/--positions", where="--page")
    if not from_page and angles is None and positions is None and pose is None:
        raise UsageError("give the pose: --pose init, --angles …, --positions … or --page N --step K")
    if page is not None and not 1 <= page <= 255:
        raise UsageError(f"page {page} is outside 1…255", where="--page")
    if unapplied and not from_page:
        raise UsageError(
            "--offsets-unapplied is for a step of the flash: --page N --step K", where="--offsets-unapplied"
        )
    goals: dict[int, int] = {}
    offs: dict[int, int] = {}
    if not from_page:
        q = opt.single_pose(robot, angles, positions, pose)
        named: set[int] = set(robot.motor_ids) if pose is not None else set()
        for text, what in ((angles, "--angles"), (positions, "--positions")):
            if text:
                named |= set(parse_id_values(text, what))
        # an angle at its limit whose nearest unit is beyond it goes a unit inside: said, not silent
        goals = checked_goals(
            {m: float(v) for m, v in zip(robot.motor_ids, q) if m in named}, guard.limits, force, warn
        )
    ctrl = _open(port)
    try:
        ctrl.version()
        where = None
        if from_page:
            from ..controller.limits import played_offsets, step_where

            raw = ctrl.upload([page])[page]
            offs = played_offsets(ctrl.upload, unapplied)
            goals = manage.step_goals(raw, page, step, offs)
            where = step_where(page, step, offs)
            guard.check_goals(goals, where=where, dry=True)
        rec = manage.move(ctrl, goals, guard, list(robot.motor_ids), torque_on, anyway, warn, where)
    finally:
        ctrl.close()
    if from_page:
        rec = {"page": page, "step": step, "offsets_added": {str(i): offs[i] for i in sorted(offs)}, **rec}
    rec = {"port": port, **rec}
    del rec["sent"]
    if _fmt(fmt) is InfoFormat.json:
        emit_json(rec)
        return
    err_console.print(f"moving {len(goals)} servo(s) with go (the controller sets each speed)", markup=False)
    _table(
        ["id", "from", "to", "to °"],
        [[i, rec["from"][i], v, f"{manage.records_deg(v):.3f}"] for i, v in rec["positions"].items()],
        right=4,
    )


@controller_app.command("read")
@handle_errors
def read_cmd(
    ctx: typer.Context,
    port: Optional[str] = PortOpt,
    ids: Optional[str] = typer.Option(None, "--ids", "-i", help="Ids to show (default: every servo that answers)."),
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Every servo's position through the controller in manage mode (Get; no toss mode): where
    the torque is off the controller shows no position (????), said as torque off; an id without
    a servo shows ----. (DARwIn's emulator reports the goal of a servo whose torque is on.)"""
    from ..controller import manage

    port = _port(ctx, port)
    want = _ids_of(ids)
    ctrl = _open(port)
    try:
        ctrl.version()
        reading = ctrl.get()
    finally:
        ctrl.close()
    recs = manage.records(reading, want)
    off = [r["id"] for r in recs if r["torque"] == "off"]
    if off:
        from ..ranges import format_ranges

        err_console.print(f"torque off on ids {format_ranges(off)}: no position shown", markup=False)
    if _fmt(fmt) is InfoFormat.json:
        emit_json({"port": port, "servos": recs})
        return
    shown = {"off": "????", "none": "----"}
    _table(
        ["id", "position", "°", "torque"],
        [
            [r["id"], shown.get(r["torque"], r["position"]), "" if r["deg"] is None else f"{r['deg']:.3f}", r["torque"]]
            for r in recs
        ],
        right=3,
    )


@controller_app.command("torque")
@handle_errors
def torque_cmd(
    ctx: typer.Context,
    state: str = typer.Argument(..., help="on or off."),
    port: Optional[str] = PortOpt,
    ids: Optional[str] = typer.Option(None, "--ids", "-i", help="Servo ids (default: every servo)."),
    fmt: Optional[InfoFormat] = FmtOpt,
) -> None:
    """Torque on or off through the controller in manage mode (on/off; RoboPlus Motion's
    per-joint torque buttons), then each servo as read shows it. Off: those joints go limp (hold
    the robot). On: a servo drives to its goal register, which manage mode cannot show for a
    servo whose torque is off (servo --port cm510:… torque on checks it, in toss mode)."""
    from ..controller import manage
    from ..ranges import format_ranges

    port = _port(ctx, port)
    v = state.lower()
    if v not in ("on", "off"):
        raise UsageError(f"expected on or off, got {state!r}", where="STATE")
    on = v == "on"
    want = _ids_of(ids)
    ctrl = _open(port)
    try:
        ctrl.version()
        before, after = manage.set_torque(ctrl, on, want, warn)
    finally:
        ctrl.close()
    named = want if want is not None else before.present
    if not on:
        err_console.print(f"torque off on ids {format_ranges(named)}: they are limp", markup=False)
    recs = manage.records(after, named)
    if _fmt(fmt) is InfoFormat.json:
        emit_json({"port": port, "torque": v, "ids": named, "servos": recs})
        return
    shown = {"off": "????", "none": "----"}
    _table(
        ["id", "position", "torque"], [[r["id"], shown.get(r["torque"], r["position"]), r["torque"]] for r in recs], 2
    )


@controller_app.command("terminal")
@handle_errors
def terminal_cmd(
    ctx: typer.Context,
    port: Optional[str] = PortOpt,
    send: Optional[Path] = typer.Option(None, "--send", help="Send this file raw, then show what comes back."),
    checksum: bool = typer.Option(False, "--checksum", help="With --send: one byte-sum byte after the file."),
    linger: float = typer.Option(1.0, "--linger", help="Seconds to keep reading after the input ends."),
) -> None:
    """A console like RoboPlus Terminal: 57600 8N1, Enter sends CR LF (?eol=cr|lf on the port),
    what the controller says goes to stdout. Interactive on a terminal (Ctrl-] quits); else
    stdin's lines are sent."""
    port = _port(ctx, port)
    import os
    import select

    from ..servo.transport import EOLS

    _seconds(linger, "--linger", 0.0, 3600)
    data = None
    if send is not None:  # (read before the port opens: a file that cannot be sent is said first)
        from ..motion import mtn

        data = mtn.read_bytes(send)
    ctrl = _open(port)
    t, enter, dev = ctrl.t, EOLS[ctrl.s.eol], ctrl.where
    out = sys.stdout.buffer

    def pump(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            data = t.read(4096, 0.05)
            if data:
                out.write(data)
                out.flush()

    try:
        if data is not None:
            t.write(data + (bytes([sum(data) & 0xFF]) if checksum else b""))
            err_console.print(f"sent {len(data)} bytes" + (" and their byte sum" if checksum else ""), markup=False)
            pump(linger)
            return
        if not sys.stdin.isatty():
            for line in sys.stdin:
                t.write(line.rstrip("\r\n").encode("latin-1", "replace") + enter)
                pump(0.2)
            pump(linger)
            return
        import termios
        import tty

        fd = sys.stdin.fileno()
        old = termios.tcgetattr(fd)
        try:
            # raw first, keeping what was typed (setraw's default TCSAFLUSH drops it), then the banner:
            # a key pressed once it shows reaches the controller
            tty.setraw(fd, termios.TCSANOW)
            err_console.print(f"connected to {dev} at 57600 8N1; Ctrl-] quits", markup=False, end="\r\n")
            while True:
                r, _, _ = select.select([fd], [], [], 0.02)
                data = t.read(4096, 0.0)
                if data:
                    out.write(data.replace(b"\n", b"\r\n"))
                    out.flush()
                if r:
                    key = os.read(fd, 64)
                    if b"\x1d" in key:
                        break
                    t.write(key.replace(b"\r", enter))
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, old)
    finally:
        t.close()


@controller_app.command("emulate")
@handle_errors
def emulate_cmd(
    image: Optional[Path] = typer.Option(
        None, "--image", help="The flash: a CM-510 image, a text .mtn or a CM-5 file (default: empty pages)."
    ),
    ids: str = typer.Option("1-18", "--ids", "-i", help="Ids of the simulated servos on its bus."),
    fault: Optional[str] = typer.Option(None, "--fault", help="off, garble=P, reset_after=BYTES, seed=N."),
    name: str = typer.Option("CM-510", "--name", help="The name it gives (v, E)."),
    firmware: str = typer.Option("emulated", "--firmware", help="The version it gives (v, E)."),
    real_time: bool = typer.Option(False, "--real-time", help="Send replies at 57600 bps (default: at once)."),
    flash_file: Optional[Path] = typer.Option(
        None,
        "--flash",
        help="Keep the flash in this file: read if it exists, else made from --image; each page saved is written "
        "to it at once (what a killed emulator held stays readable).",
    ),
    list_form: str = typer.Option(
        "table",
        "--list-form",
        help="How List answers: table ([PAGE:STEP:NEXT:EXIT], protocol.txt) or names (with each page's name, as "
        "DARwIn's emulator sends it).",
    ),
    lacks: Optional[str] = typer.Option(
        None,
        "--lacks",
        help="Commands it does not answer, comma-separated (e.g. RDownload,rplay or List): a controller without "
        "them, to try what a client does then.",
    ),
) -> None:
    """Serve an emulated CM-510 on a pseudo-terminal until stopped: its motion flash, the
    RoboPlus Motion commands, its player, toss mode, over a simulated AX-12 bus. The first line
    of stdout is the terminal's path (use it as --port)."""
    from ..controller.emulator import CM510, ControllerFaults, Settings, serve_pty
    from ..model import builtin
    from ..servo.simulator import SimBus
    from ..servo.transport import parse_ids

    id_list = parse_ids(ids)
    faults = ControllerFaults.parse(fault)
    if list_form not in Settings.LIST_FORMS:
        raise UsageError(f"{list_form!r}: use {' or '.join(Settings.LIST_FORMS)}", where="--list-form")
    lacked = [c.strip() for c in (lacks or "").split(",") if c.strip()]
    for c in lacked:
        if c not in Settings.COMMANDS:
            raise UsageError(f"{c!r} is not one of {', '.join(Settings.COMMANDS)}", where="--lacks")
    flash_bytes = None
    if image is not None:
        from ..controller.flash import image_of_file

        flash_bytes = image_of_file(image)[0]
    store = None
    if flash_file is not None:
        from ..controller.emulator import FlashFile

        store = FlashFile(flash_file, flash_bytes)
        flash_bytes = store.data
    r = builtin()
    bus = SimBus.with_ids(id_list, {mo.id: mo.init for mo in r.motors})
    settings = Settings(name=name, version=firmware, list_form=list_form, lacks=frozenset(lacked))
    ctrl = CM510(bus, flash_bytes, settings, faults, on_save=store.save if store else None)
    try:
        serve_until_stopped(
            lambda ready, stop: serve_pty(ctrl, ready, stop, pace=1.0 if real_time else 0.0),
            f"emulating a {name} (57600 bps) with AX-12 ids {ids} on {{path}}; Ctrl-C stops",
        )
    finally:
        if store is not None:
            store.close()


def _seconds(value: float, what: str, lo: float, hi: float) -> None:
    """A number of seconds in [lo, hi] (a NaN or a negative one is a usage error, exit 2)."""
    import math

    if not (math.isfinite(value) and lo <= value <= hi):
        raise UsageError(f"{value} must be a number of seconds in [{lo:g}, {hi:g}]", where=what)
