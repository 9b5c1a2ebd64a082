"""The one exception tree of bioloidctl.

Every error a user can cause (a malformed file, a wrong count, an out-of-limit angle, an
unreachable target, a dead port) is a :class:`BioloidError`. Its ``str()`` is a one-line message
naming what was wrong and where; the CLI prints it and exits with :attr:`BioloidError.exit_code`.
"""

from __future__ import annotations


def shown(text: str, keep: str = "") -> str:
    """``text`` as a message or a table shows it: each control character (C0, DEL, C1; a page
    name read from a file or a flash may hold any byte) escaped as ``repr`` escapes it
    (``\\x1b``, ``\\n``, ``\\t``; and the invisible format characters and line separators of
    :func:`_hidden`, ``\\u202e``), so that a name never moves the cursor, clears a terminal or
    breaks a one-line message; the rest as it is (non-ASCII letters too). The one helper every
    message, warning and table cell goes through; ``keep``: characters left as they are (a table
    cell's line breaks)."""
    s = str(text)
    if not any(_hidden(c) and c not in keep for c in s):
        return s
    return "".join(repr(c)[1:-1] if _hidden(c) and c not in keep else c for c in s)


#: what a terminal acts on or shows as nothing beyond the controls: the bidirectional marks,
#: embeddings, overrides and isolates (U+202E turns the rest of a line around), the zero-width
#: space, word joiner and invisible operators, U+180E, U+FEFF, and the line and paragraph
#: separators (a line break to some terminals and editors). Not the zero-width (non-)joiners,
#: the soft hyphen or the tag characters: scripts and emoji need them, and they reorder nothing.
_INVISIBLE = frozenset(
    [0x061C, 0x180E, 0x200B, 0x200E, 0x200F, 0x2028, 0x2029, 0xFEFF]
    + list(range(0x202A, 0x202F))
    + list(range(0x2060, 0x2065))
    + list(range(0x2066, 0x206A))
)


def _hidden(c: str) -> bool:
    """A control (C0, DEL, C1) or one of :data:`_INVISIBLE`."""
    o = ord(c)
    return o < 32 or 127 <= o < 160 or o in _INVISIBLE


class BioloidError(Exception):
    """Base class of every error bioloidctl raises on bad input."""

    exit_code = 1

    def __init__(self, message: str, *, where: str | None = None) -> None:
        message = shown(" ".join(str(message).split()))  # one line, whatever a library's text held
        where = None if where is None else shown(where)
        self.message = message
        self.where = where
        super().__init__(f"{where}: {message}" if where else message)


class UsageError(BioloidError):
    """A command-line value that does not parse (wrong count, bad number, unknown name)."""

    exit_code = 2


class InterruptError(BioloidError):
    """A Ctrl-C (or SIGTERM) that was handled: what it interrupted was put right, or the message
    says what is left to do (exit 130). Its message is printed as it is, without ``error:``."""

    exit_code = 130


class ModelError(BioloidError):
    """A robot description (.rbt, limits file) that is malformed or inconsistent."""


class LimitsError(ModelError):
    """A joint-limits file or override that is malformed or unusable (NaN, beyond the servo's
    range, min > max): a bad command-line value, exit 2, before anything moves."""

    exit_code = 2


class RbtParseError(ModelError):
    """An .rbt file that is not well-formed XML or breaks the format."""


class FrameError(BioloidError):
    """An unknown frame name, or frames that are not connected (a usage error: exit 2)."""

    exit_code = 2


class JointLimitError(BioloidError):
    """A pose (a goal, a step, a page, a walk's sample, a simulated start pose) beyond the model's
    joint limits, refused before anything moves, is written or is simulated. One rule in every
    command (servo, controller, motion, sim, walk, fk --strict): exit 2, a bad input, as a
    refusal without the flag that confirms it is (:class:`UnsafeWriteError`): the input,
    ``--limits`` or ``--force`` decides."""

    exit_code = 2


class PageLimitError(JointLimitError):
    """Motion pages beyond the joint limits, refused before the controller's flash is written or
    its player started (``--force`` or ``--limits`` decides, exit 2)."""


class UnreachableError(BioloidError):
    """An inverse-kinematics target that no in-limit configuration reaches."""


class MissingDependencyError(BioloidError):
    """An optional extra that a command needs is not installed (the message names it)."""

    exit_code = 2


class SimulationError(BioloidError):
    """A physics simulation that cannot start (self-collision, limits) or went unstable (NaN)."""


class SimulationLimitError(SimulationError, JointLimitError):
    """A simulation refused before it starts: a pose it would play is beyond the joint limits
    (exit 2, as every limit refusal; still a :class:`SimulationError` to what catches those)."""


class InputError(BioloidError):
    """A malformed record in a batch input (JSON Lines, CSV)."""


class ServoError(BioloidError):
    """A servo bus problem: a dead port, a timeout, a status error bit."""


class UnsafeWriteError(ServoError):
    """A write that would change what a servo is (its id, baud rate, wheel mode, no torque …),
    refused without the flag that confirms it (a usage error: exit 2)."""

    exit_code = 2


class PortError(ServoError):
    """The serial port cannot be opened or used."""


class ServoTimeoutError(ServoError):
    """No (valid) status reply within the timeout and retries."""


class ServoStatusError(ServoError):
    """A status reply with error bits set."""

    def __init__(self, message: str, *, servo_id: int, error: int, where: str | None = None) -> None:
        self.servo_id = servo_id
        self.error = error
        super().__init__(message, where=where)
