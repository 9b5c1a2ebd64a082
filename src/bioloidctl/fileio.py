"""Small file helpers shared by every layer: inputs read within a cap (regular files only),
outputs written atomically (no partial output file), several outputs all or none, and an input
never replaced by an output.

* :func:`read_input` reads an input: a regular file (or stdin, ``-``, where a command takes it),
  at most ``cap`` bytes (counted as read, not trusted from ``st_size``: ``/dev/zero`` says 0); a
  FIFO, a device, a socket or a folder is refused in one line before it is opened, so nothing
  hangs on a pipe without a writer or reads without end.
* :func:`refuse_same` refuses an output that names an input (the same file, or the same path
  when it does not exist yet). Inside a :func:`command_scope` (every command runs in one) the
  inputs read are remembered, and every writer here refuses to replace one of them: a report
  folder, a play list's files, whatever the command line did not show.
* :func:`write_atomic` writes through a temporary file in the target's folder and a rename;
  :func:`all_or_nothing` stages every file written inside it (:func:`write_atomic`,
  :func:`write_many`, :class:`StagedDir`) and moves them into place together only when all are
  staged. Temporary names are short (``.`` + 8 random characters + ``.tmp``): a target name as
  long as the file system allows (``NAME_MAX``, 255 bytes) never fails for the temporary's sake.
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import os
import stat
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from .errors import BioloidError, InputError, UsageError

#: a staged temporary file or folder: "." + 8 random characters + ".tmp" (13 bytes)
_TMP = {"prefix": ".", "suffix": ".tmp"}

#: the cap of a small JSON settings file (a limits file, a masses file, walk parameters, a tuner's
#: start): each holds a few kilobytes; a megabyte is headroom
MAX_JSON_BYTES = 1 << 20


def _umask() -> int:
    """The process's umask (read by setting it, then putting it back)."""
    umask = os.umask(0)
    os.umask(umask)
    return umask


# --- inputs --------------------------------------------------------------------------------------

#: the inputs the running command has read: (st_dev, st_ino) → what it was (a label)
_INPUTS: contextvars.ContextVar[dict[tuple[int, int], str] | None] = contextvars.ContextVar(
    "bioloidctl_inputs", default=None
)


@contextlib.contextmanager
def command_scope() -> Iterator[None]:
    """One command's run: the inputs it reads (:func:`read_input`, :func:`note_input`) are
    remembered until it ends, and no writer here replaces one of them."""
    token = _INPUTS.set({})
    try:
        yield
    finally:
        _INPUTS.reset(token)


def note_input(path: str | os.PathLike[str], label: str | None = None) -> None:
    """Remember ``path`` as an input of the running command (nothing outside a command's scope)."""
    inputs = _INPUTS.get()
    if inputs is None or str(path) == "-":
        return
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return
    inputs.setdefault((st.st_dev, st.st_ino), label or str(path))


def _input_label(path: Path) -> str | None:
    inputs = _INPUTS.get()
    if not inputs:
        return None
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return inputs.get((st.st_dev, st.st_ino))


def _refuse_input_target(p: Path) -> None:
    label = _input_label(p)
    if label is not None:
        what = "" if label == str(p) else f" ({label})"
        raise UsageError(
            f"is an input of this command{what}: an input is never overwritten; write the output elsewhere",
            where=str(p),
        )


def kind_of_node(mode: int) -> str | None:
    """``None`` for a regular file, else what the node is (``"a folder"``, ``"a FIFO (named
    pipe)"``, ``"a device"``, ``"a socket"``)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_input(
    path: str | os.PathLike[str],
    cap: int,
    *,
    what: str = "an input",
    error: type[BioloidError] = InputError,
    stdin: bool = False,
) -> bytes:
    """The bytes of the input ``path``: a regular file (``-``: stdin, when ``stdin``), at most
    ``cap`` bytes. Anything else is one ``error`` line naming the file: no such file, a folder,
    a FIFO, a device or a socket (refused before it is opened: a FIFO without a writer would
    hang, a device read without end), over ``cap`` (``cap + 1`` bytes are read at most, whatever
    ``st_size`` says), unreadable. ``what`` names the input in the cap's message."""
    where = "stdin" if str(path) == "-" else str(path)
    if str(path) == "-":
        if not stdin:
            raise error("- (stdin) is not taken here: name a file", where=where)
        import sys

        data = sys.stdin.buffer.read(cap + 1)
        if len(data) > cap:
            raise error(f"over the {cap}-byte limit of {what}", where=where)
        return data
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise error("no such file", where=where) from None
    except OSError as exc:
        raise error(f"cannot read: {exc.strerror}", where=where) from None
    node = kind_of_node(mode)
    if node is not None:
        raise error(f"is {node}, not a file", where=where)
    try:  # (O_NONBLOCK: should it have become a FIFO since, the open does not wait for a writer)
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise error(f"cannot read: {exc.strerror}", where=where) from None
    try:
        st = os.fstat(fd)
        node = kind_of_node(st.st_mode)
        if node is not None:
            raise error(f"is {node}, not a file", where=where)
        if st.st_size > cap:
            raise error(f"file is {st.st_size} bytes, over the {cap}-byte limit of {what}", where=where)
        parts, have = [], 0
        while have <= cap:
            chunk = os.read(fd, min(1 << 20, cap + 1 - have))
            if not chunk:
                break
            parts.append(chunk)
            have += len(chunk)
        if have > cap:
            raise error(f"over the {cap}-byte limit of {what}", where=where)
    except OSError as exc:
        raise error(f"cannot read: {exc.strerror}", where=where) from None
    finally:
        os.close(fd)
    inputs = _INPUTS.get()
    if inputs is not None:
        inputs.setdefault((st.st_dev, st.st_ino), where)
    return b"".join(parts)


def unique_keys(error: type[BioloidError], where: str | None):
    """A ``json.loads`` ``object_pairs_hook`` that refuses a key given twice in one object (JSON
    takes the last silently; which one is meant?) with one ``error`` line at ``where``: every JSON
    file bioloidctl reads takes it (:func:`read_json`, the gyro file)."""

    def once(pairs):
        out = {}
        for k, v in pairs:
            if k in out:
                raise error(f"key {k!r} is given twice in one object (which one is meant?)", where=where)
            out[k] = v
        return out

    return once


def read_json(
    path: str | os.PathLike[str],
    *,
    what: str = "a JSON file",
    error: type[BioloidError] = InputError,
    cap: int = MAX_JSON_BYTES,
    stdin: bool = False,
):
    """A small JSON file (:func:`read_input`, at most ``cap`` bytes) parsed; bad UTF-8, bad
    JSON, a key given twice in one object, JSON nested too deep to parse (``[`` × 100 000) or an
    integer too long to convert is one ``error`` line."""
    import json

    where = "stdin" if str(path) == "-" else str(path)
    data = read_input(path, cap, what=what, error=error, stdin=stdin)
    try:
        return json.loads(data.decode("utf-8"), object_pairs_hook=unique_keys(error, where))
    except UnicodeDecodeError:
        raise error("not valid JSON: not UTF-8 text", where=where) from None
    except json.JSONDecodeError as exc:
        raise error(f"not valid JSON: {exc}", where=where) from None
    except ValueError:  # an integer of more digits than Python converts (4300)
        raise error("not valid JSON: a number too long to read (over 4300 digits)", where=where) from None
    except RecursionError:
        raise error("not valid JSON: nested too deep", where=where) from None


def check_stream_input(path: str | os.PathLike[str], error: type[BioloidError] = InputError) -> None:
    """An input read as a stream (a batch of JSON Lines): a regular file or a pipe (a FIFO, a
    process substitution ``<(…)``); a folder, a device or a socket is one ``error`` line."""
    if str(path) == "-":
        return
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise error("no such file", where=str(path)) from None
    except OSError as exc:
        raise error(f"cannot read: {exc.strerror}", where=str(path)) from None
    node = kind_of_node(mode)
    if node is not None and not stat.S_ISFIFO(mode):
        raise error(f"is {node}, not a file", where=str(path))
    note_input(path)


def refuse_same(
    inputs: Iterable[tuple[str, str | os.PathLike[str] | None]],
    outputs: Iterable[tuple[str, str | os.PathLike[str] | None]],
) -> None:
    """Refuse (:class:`UsageError`, exit 2, one line naming both) an output that is one of the
    inputs: the same file (``st_dev``, ``st_ino``: a hard link or another spelling too; the same
    resolved path where the output cannot be looked at). An input that does not exist has
    nothing to lose (a named limit set, a file a command starts).
    ``inputs`` and ``outputs`` are ``(label, path)`` pairs (labels as the user wrote them:
    ``--params``, ``-o``); ``None`` and ``-`` (stdin, stdout) are skipped. Call it before any
    work; the writers here also refuse to replace an input the command has read
    (:func:`command_scope`)."""

    def ident(p) -> tuple:
        try:
            st = os.stat(p)
            return ("file", st.st_dev, st.st_ino)
        except (OSError, ValueError):
            return ("path", os.path.realpath(p))

    ins = []
    for label, p in inputs:
        if p is not None and str(p) != "-" and _exists(Path(p)):
            ins.append((label, p, ident(p)))
            ins.append((label, p, ("path", os.path.realpath(p))))
    for olabel, o in outputs:
        if o is None or str(o) == "-":
            continue
        key = ident(o)
        for ilabel, i, ikey in ins:
            if key == ikey:
                same = str(o) if str(o) == str(i) else f"{o} (= {i})"
                raise UsageError(
                    f"{same} is both the input {ilabel} and the output {olabel}: an input is never "
                    "overwritten; write the output elsewhere"
                )


# --- outputs -------------------------------------------------------------------------------------


def _check_target(p: Path) -> None:
    if _exists(p):
        try:
            mode = os.stat(p).st_mode
        except OSError:
            mode = 0
        if not stat.S_ISREG(mode):  # a device, a FIFO, a directory: never replaced by a file
            raise OSError(errno.EINVAL, "not a regular file: refusing to replace it", str(p))


def _exists(p: Path) -> bool:
    try:
        return os.path.lexists(p)
    except (OSError, ValueError):
        return False


def _existing_folder(p: Path) -> Path:
    """The nearest of ``p``'s ancestors that exists (``p``'s own folder when it does)."""
    base = p.parent if str(p.parent) else Path(".")
    while not _exists(base) and str(base.parent) != str(base):
        base = base.parent
    return base if _exists(base) else Path(".")


def _check_names(p: Path) -> None:
    """Each name of ``p`` that does not exist yet fits the file system (``NAME_MAX`` bytes)."""
    q, new = p, []
    while not _exists(q) and q.name:
        new.append(q.name)
        q = q.parent
    try:
        name_max = os.pathconf(q if str(q) else ".", "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        name_max = 255
    for name in new:
        if len(os.fsencode(name)) > name_max:
            raise OSError(errno.ENAMETOOLONG, f"File name too long (more than {name_max} bytes)", str(p))


def _write_temp(folder: Path, target: Path, data: bytes) -> str:
    """``data`` in a new temporary file in ``folder`` (mode: an ordinary new file's); its path."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, **_TMP)
    except OSError as exc:  # name the file the user asked for, not the temporary one
        raise OSError(exc.errno, exc.strerror, str(target)) from None
    try:
        try:
            fh = os.fdopen(fd, "wb")
        except BaseException:
            os.close(fd)
            raise
        try:
            with fh:
                fh.write(data)
        except OSError as exc:  # a full disk (ENOSPC), a quota: name the file the user asked for
            raise OSError(exc.errno, f"{exc.strerror or exc} while writing it; nothing written", str(target)) from None
        os.chmod(tmp, 0o666 & ~_umask())  # as an ordinary new file, not mkstemp's 0600
    except BaseException:
        _unlink(tmp)
        raise
    return tmp


def _unlink(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass


class _Outputs:
    """The outputs staged by :func:`all_or_nothing`: files (temporary, target) and folders
    (:class:`StagedDir`), in the order written."""

    def __init__(self) -> None:
        self.items: list[tuple[str, object, Path]] = []  # ("file", tmp, target) | ("dir", StagedDir, target)
        self.stages: list[Path] = []  # the staging folders of StagedDirs: files inside them are staged already

    def inside_stage(self, p: Path) -> bool:
        try:
            ap = p.resolve()
        except OSError:
            return False
        return any(s == ap or s in ap.parents for s in self.stages)

    def add_file(self, p: Path, data: bytes) -> None:
        _check_names(p)
        folder = _existing_folder(p)
        if not folder.is_dir():
            raise OSError(errno.ENOTDIR, f"{folder} is not a folder", str(p))
        for kind, _obj, target in self.items:  # the same target twice: the last one wins
            if kind == "file" and target == p:
                raise UsageError("is named twice as an output", where=str(p))
        self.items.append(("file", _write_temp(folder, p, data), p))

    def commit(self) -> None:
        try:
            for kind, obj, target in self.items:  # every check before the first rename
                if kind == "file":
                    _check_target(target)
                    _refuse_input_target(target)
                else:
                    obj._check()  # type: ignore[attr-defined]
            with _interrupts_deferred():  # all renamed, or (an error) none: a Ctrl-C lands after
                for kind, obj, target in self.items:
                    if kind == "file":
                        target.parent.mkdir(parents=True, exist_ok=True)
                        os.replace(obj, target)  # type: ignore[arg-type]
                    else:
                        obj._move()  # type: ignore[attr-defined]
        finally:
            self.abort()

    def abort(self) -> None:
        import shutil

        for kind, obj, _target in self.items:
            if kind == "file":
                _unlink(obj)  # type: ignore[arg-type]
            else:
                shutil.rmtree(obj.stage, ignore_errors=True)  # type: ignore[attr-defined]
        self.items = []


_OUTPUTS: contextvars.ContextVar[_Outputs | None] = contextvars.ContextVar("bioloidctl_outputs", default=None)


@contextlib.contextmanager
def all_or_nothing() -> Iterator[None]:
    """Several outputs, all or none: every file written inside (by :func:`write_atomic`,
    :func:`write_many`, :class:`StagedDir`) is staged as a temporary file (or folder) in the
    nearest existing folder of its target, and only when the block ends without an error are
    they renamed into place, in the order written, with Ctrl-C held back until the last rename
    (the folders they go in are made then too). An error or an interrupt before that leaves no
    output and no temporary behind. Inside another, it joins the outer one."""
    if _OUTPUTS.get() is not None:
        yield
        return
    tx = _Outputs()
    token = _OUTPUTS.set(tx)
    try:
        yield
    except BaseException:
        _OUTPUTS.reset(token)
        tx.abort()
        raise
    _OUTPUTS.reset(token)
    tx.commit()


def write_atomic(path: str | os.PathLike[str], data: bytes, *, replace_input: bool = False) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename (inside
    :func:`all_or_nothing`: staged until the block ends). A FIFO, a device or a folder is never
    replaced; nor an input of the running command, unless ``replace_input`` (an edit in place)."""
    p = Path(path)
    _check_target(p)
    if not replace_input:
        _refuse_input_target(p)
    tx = _OUTPUTS.get()
    if tx is not None and not tx.inside_stage(p):
        tx.add_file(p, data)
        return
    _check_names(p)
    tmp = _write_temp(p.parent if str(p.parent) else Path("."), p, data)
    try:
        os.replace(tmp, p)
    except BaseException:
        _unlink(tmp)
        raise


def keep_backup(path: str | os.PathLike[str]) -> Path:
    """Copy the file at ``path`` to a new backup beside it and return its path: ``FILE.bak``, or
    when that exists ``FILE.1.bak``, ``FILE.2.bak`` … — created exclusively (:func:`write_new`),
    so no backup is ever overwritten, not even by two runs at once."""
    import errno

    p = Path(path)
    data = p.read_bytes()
    for k in range(10_000):
        cand = p.with_name(f"{p.name}.bak" if k == 0 else f"{p.name}.{k}.bak")
        try:
            write_new(cand, data)
            return cand
        except FileExistsError:
            continue
    raise OSError(errno.EEXIST, "10000 backups of it exist: remove some", str(p))


def write_new(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path``, which must not exist (:class:`FileExistsError` if it does, and
    it is left as it was): written whole under a temporary name, then linked into place — a link
    never replaces a file, so two writers cannot both get one name. Where links are not
    supported (FAT), the file is created exclusively (``O_EXCL``) and removed again on a failure."""
    import errno

    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.exists() or p.is_symlink():
        raise FileExistsError(errno.EEXIST, "exists: refusing to replace it", str(p))
    try:
        fd, tmp = tempfile.mkstemp(dir=parent, **_TMP)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(p)) from None
    try:
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
        except OSError as exc:  # a full disk (ENOSPC), a quota: name the file the user asked for
            raise OSError(exc.errno, f"{exc.strerror or exc} while writing it; nothing written", str(p)) from None
        os.chmod(tmp, 0o666 & ~_umask())
        try:
            os.link(tmp, p)
            return
        except FileExistsError:
            raise FileExistsError(errno.EEXIST, "exists: refusing to replace it", str(p)) from None
        except OSError as exc:
            if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOSYS, errno.EXDEV, errno.EMLINK):
                raise OSError(exc.errno, exc.strerror, str(p)) from None
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
        try:
            out = os.open(p, flags, 0o666)
        except FileExistsError:
            raise FileExistsError(errno.EEXIST, "exists: refusing to replace it", str(p)) from None
        try:
            with os.fdopen(out, "wb") as fh:
                fh.write(data)
        except BaseException as exc:
            os.unlink(p)
            if isinstance(exc, OSError):
                raise OSError(exc.errno, f"{exc.strerror or exc} while writing it; nothing written", str(p)) from None
            raise
    finally:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass


def write_many(items: list[tuple[str | os.PathLike[str], bytes]]) -> None:
    """Several files, all or none (:func:`all_or_nothing`): each is staged in its target's
    folder (or the nearest that exists), and only when every one is written are they renamed
    into place in the order given (put the file that names the others last). An error or an
    interrupt before that leaves no file behind; the folders the files go in are made at that
    moment too."""
    paths = [Path(p) for p, _ in items]
    for p in paths:
        _check_target(p)
        _refuse_input_target(p)
    with all_or_nothing():
        for p, (_, data) in zip(paths, items):
            write_atomic(p, data)


class StagedDir:
    """An output folder built in a hidden folder beside it and moved into place when complete:
    ``with StagedDir(out) as d: write files in d``. On an error or an interrupt nothing of it is
    left; files already in ``out`` that the run did not write are kept. Inside
    :func:`all_or_nothing` the move waits for the block's end."""

    def __init__(self, target: str | os.PathLike[str]) -> None:
        self.target = Path(target)

    def __enter__(self) -> Path:
        t = self.target
        if t.exists() and not t.is_dir():
            raise OSError(errno.ENOTDIR, "exists and is not a folder", str(t))
        _check_names(t / "x")
        parent = _existing_folder(t)  # the folders up to it are made when it moves into place
        try:
            self.stage = Path(tempfile.mkdtemp(dir=parent, **_TMP)).resolve()
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, str(t)) from None
        self._tx = _OUTPUTS.get()
        if self._tx is not None:
            self._tx.stages.append(self.stage)
        return self.stage

    def __exit__(self, exc_type, exc, tb) -> None:
        import shutil

        if isinstance(exc, OSError) and exc.filename is not None:  # named as asked, not by the hidden folder
            try:
                inside = Path(os.fsdecode(exc.filename)).resolve().relative_to(self.stage)
            except (ValueError, OSError, TypeError):
                inside = None
            if inside is not None:
                shutil.rmtree(self.stage, ignore_errors=True)
                name = self.target / inside if str(inside) != "." else self.target
                raise OSError(exc.errno, exc.strerror, str(name)) from None
        if exc_type is None and self._tx is not None:  # moved with the block's other outputs
            self._tx.items.append(("dir", self, self.target))
            return
        try:
            if exc_type is None:
                self._check()
                with _interrupts_deferred():  # a Ctrl-C now lands after the folder is whole
                    self._move()
        finally:
            shutil.rmtree(self.stage, ignore_errors=True)

    def _files(self) -> list[Path]:
        return [f for f in sorted(self.stage.rglob("*")) if f.is_file()]

    def _check(self) -> None:
        t = self.target
        if t.exists() and not t.is_dir():
            raise OSError(errno.ENOTDIR, "exists and is not a folder", str(t))
        if t.exists():
            for f in self._files():
                dest = t / f.relative_to(self.stage)
                _check_target(dest)
                _refuse_input_target(dest)

    def _move(self) -> None:
        t = self.target
        if not t.exists():
            t.parent.mkdir(parents=True, exist_ok=True)
            os.chmod(self.stage, 0o777 & ~_umask())  # mkdtemp's 0700 → a folder's usual mode
            os.replace(self.stage, t)  # one rename: the folder appears whole
            return
        for f in self._files():
            dest = t / f.relative_to(self.stage)
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(f, dest)


@contextlib.contextmanager
def _interrupts_deferred():
    """A Ctrl-C (SIGINT) while inside is held back and raised as the usual ``KeyboardInterrupt``
    on leaving: a few renames that must all happen, or none. Only the main thread can set a
    signal handler; elsewhere nothing is deferred."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[tuple] = []
    old = signal.signal(signal.SIGINT, lambda *a: caught.append(a))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if caught and old is not signal.SIG_IGN:
        if callable(old):
            old(*caught[0])
        raise KeyboardInterrupt


def check_writable(path: str | os.PathLike[str], folder: bool = False) -> None:
    """Fail now, before any work, when ``path`` (a file, or a ``folder``) cannot be written:
    its folder (or the nearest existing ancestor) must take a new file, and each new name must
    fit the file system."""
    p = Path(path)
    if folder:
        if p.exists() and not p.is_dir():
            raise OSError(errno.ENOTDIR, "exists and is not a folder", str(p))
        base = p
        _check_names(p / "x")
    else:
        _check_target(p)
        if p.is_dir():
            raise OSError(errno.EISDIR, "is a folder", str(p))
        _check_names(p)
        base = p.parent if str(p.parent) else Path(".")
    while not base.exists():
        base = base.parent if str(base.parent) != str(base) else Path(".")
        if str(base) in ("", "."):
            base = Path(".")
            break
    if not base.is_dir():
        raise OSError(errno.ENOTDIR, f"{base} is not a folder", str(p))
    if not os.access(base, os.W_OK | os.X_OK):
        raise OSError(errno.EACCES, "cannot be written (permission denied)", str(p))
    _probe(base, p)


def _probe(folder: Path, target: Path) -> None:
    """Create and remove a temporary file in ``folder``: what ``os.access`` does not see (a
    read-only file system, ``/proc``, a root user's view of a folder's mode) fails now, naming
    ``target``."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, **_TMP)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot be written ({exc.strerror})", str(target)) from None
    os.close(fd)
    _unlink(tmp)
