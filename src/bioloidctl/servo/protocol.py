"""Dynamixel Protocol 1.0 packets: a pure codec (no I/O).

Packet: ``FF FF ID LEN X P1…PN CHK`` with ``LEN = N + 2`` and ``CHK = ~(ID + LEN + X + ΣP) & 0xFF``;
``X`` is the instruction (instruction packets) or the error byte (status packets).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from ..errors import BioloidError

BROADCAST = 0xFE
HEADER = b"\xff\xff"

PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
RESET = 0x06
SYNC_WRITE = 0x83
INSTRUCTIONS = {
    PING: "PING",
    READ: "READ",
    WRITE: "WRITE",
    REG_WRITE: "REG_WRITE",
    ACTION: "ACTION",
    RESET: "RESET",
    SYNC_WRITE: "SYNC_WRITE",
}

ERROR_BITS = (
    (6, "instruction error"),
    (5, "overload"),
    (4, "checksum error"),
    (3, "range error"),
    (2, "overheating"),
    (1, "angle limit error"),
    (0, "input voltage error"),
)


class PacketError(BioloidError):
    """A malformed packet (bad header, length, checksum)."""


def checksum(body: bytes | bytearray | Iterable[int]) -> int:
    """``~(sum) & 0xFF`` over ID, LEN, instruction/error and parameters."""
    return (~sum(body)) & 0xFF


@dataclass(frozen=True)
class Packet:
    """One packet: ``code`` is the instruction or, in a status packet, the error byte."""

    id: int
    code: int
    params: bytes = b""

    def encode(self) -> bytes:
        if not 0 <= self.id <= 0xFE:
            raise PacketError(f"id {self.id} is outside 0…254")
        if len(self.params) > 250:
            raise PacketError(f"{len(self.params)} parameters is too many for one packet")
        body = bytes((self.id, len(self.params) + 2, self.code)) + bytes(self.params)
        return HEADER + body + bytes((checksum(body),))


def instruction(servo_id: int, instr: int, params: Iterable[int] = ()) -> bytes:
    """Encode an instruction packet."""
    return Packet(servo_id, instr, bytes(params)).encode()


def status(servo_id: int, error: int, params: Iterable[int] = ()) -> bytes:
    """Encode a status packet."""
    return Packet(servo_id, error, bytes(params)).encode()


def decode(data: bytes) -> Packet:
    """Strict decode of exactly one packet."""
    if len(data) < 6:
        raise PacketError(f"packet of {len(data)} bytes is too short (6 at least)")
    if data[:2] != HEADER:
        raise PacketError(f"bad header {data[:2].hex(' ')}")
    sid, length = data[2], data[3]
    if sid == 0xFF:
        raise PacketError("id 0xFF is not valid")
    if length < 2 or len(data) != length + 4:
        raise PacketError(f"length byte {length} does not match the {len(data)}-byte packet")
    body = data[2:-1]
    if checksum(body) != data[-1]:
        raise PacketError(f"checksum {data[-1]:02X}, expected {checksum(body):02X}")
    return Packet(sid, data[4], bytes(data[5:-1]))


class StreamDecoder:
    """Incremental decoder: feed bytes, get whole valid packets; resynchronises on noise,
    corrupted and partial packets (a bad candidate drops one byte and the search goes on)."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.dropped = 0

    def feed(self, data: bytes) -> Iterator[Packet]:
        self.buf += data
        while True:
            i = self.buf.find(HEADER)
            if i < 0:
                keep = 1 if self.buf.endswith(b"\xff") else 0
                self.dropped += len(self.buf) - keep
                del self.buf[: len(self.buf) - keep]
                return
            if i:
                self.dropped += i
                del self.buf[:i]
            # skip extra FF bytes of a longer run (FF FF FF id …)
            while len(self.buf) >= 3 and self.buf[2] == 0xFF:
                del self.buf[0]
                self.dropped += 1
            if len(self.buf) < 4:
                return
            length = self.buf[3]
            if length < 2:
                del self.buf[0]
                self.dropped += 1
                continue
            total = length + 4
            if len(self.buf) < total:
                return
            cand = bytes(self.buf[:total])
            if checksum(cand[2:-1]) == cand[-1]:
                del self.buf[:total]
                yield Packet(cand[2], cand[4], cand[5:-1])
            else:
                del self.buf[0]
                self.dropped += 1


def error_messages(error: int) -> list[str]:
    """The status error bits, as words."""
    return [text for bit, text in ERROR_BITS if error & (1 << bit)]


def sync_write(address: int, data: dict[int, bytes]) -> bytes:
    """A SYNC_WRITE packet: the same ``len`` bytes at ``address`` for several ids."""
    if not data:
        raise PacketError("SYNC_WRITE needs at least one servo")
    sizes = {len(v) for v in data.values()}
    if len(sizes) != 1:
        raise PacketError("SYNC_WRITE needs the same data length for every servo")
    n = sizes.pop()
    params = bytearray((address, n))
    for sid, payload in data.items():
        params.append(sid)
        params += payload
    return instruction(BROADCAST, SYNC_WRITE, params)


def le16(value: int) -> bytes:
    return bytes((value & 0xFF, (value >> 8) & 0xFF))


def value_bytes(value: int, size: int) -> bytes:
    return bytes((value & 0xFF,)) if size == 1 else le16(value)


def value_of(data: bytes) -> int:
    return data[0] if len(data) == 1 else data[0] | (data[1] << 8)
