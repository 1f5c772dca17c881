"""The link's messages: msgpack maps, versioned, sequenced, stamped with the sender's clock.

Never pickle: a pickle from the network runs code on arrival. A message is one msgpack map
with `v` (protocol version), `k` (kind), `seq` (the sender's counter, rising by one per
message of that kind) and `t` (the sender's `time.perf_counter()` when it was sent), plus the
kind's fields. Joint and Cartesian vectors travel as little-endian float64 bytes, exact and
cheap. A field in `OPTIONAL` may be left out (a sender of before it still speaks the same
version); present, it is checked like any other. `decode` refuses anything else — not
msgpack, truncated, larger than `MAX_BYTES`, a missing, unknown or mistyped field, a
non-finite number, another version — with a
`MessageError` whose `reason` is the counter it goes to; it lets no other exception out.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import msgpack
import numpy as np

from acef.errors import DeviceError

VERSION = 1
MAX_BYTES = 4096  # the largest message we accept (a welcome for a 7-DoF arm is ~700 bytes)
MAX_VECTOR = 32  # entries in any vector field
REASONS = ("malformed", "truncated", "oversized", "version")
_DOUBLES = [struct.Struct(f"<{n}d") for n in range(MAX_VECTOR + 1)]


class MessageError(DeviceError):
    """A message that was refused; `reason` is one of `REASONS`."""

    def __init__(self, reason: str, detail: str):
        self.reason = reason
        super().__init__(f"{reason} message: {detail}")


def _vector(value: Any) -> bool:
    """float64 bytes, all finite (any length up to MAX_VECTOR; receivers check the length)."""
    if type(value) is not bytes or len(value) % 8 or len(value) > 8 * MAX_VECTOR:
        return False
    # a sum is finite only if every entry is (robot values are far from overflowing it)
    return math.isfinite(sum(_DOUBLES[len(value) // 8].unpack(value)))


def _number(value: Any) -> bool:
    return type(value) is float and math.isfinite(value)


def _optional_number(value: Any) -> bool:
    return value is None or _number(value)


def _count(value: Any) -> bool:
    return type(value) is int and value >= -1  # -1: "none yet"


def _text(value: Any) -> bool:
    return type(value) is str


def _names(value: Any) -> bool:
    return type(value) is list and len(value) <= MAX_VECTOR and all(
        type(v) is str for v in value)


def _counters(value: Any) -> bool:
    return type(value) is dict and len(value) <= MAX_VECTOR and all(
        type(v) is int and v >= 0 for v in value.values())


FIELDS: dict[str, dict[str, Callable[[Any], bool]]] = {
    # leader → robot: open a session; `robot` is the robot the leader's IK is built for
    "hello": {"robot": _text, "client": _text, "rate_hz": _number},
    # robot → leader: the session is open; what the leader needs to know about the robot
    "welcome": {
        "robot": _text, "joints": _names, "home": _vector, "q": _vector, "lower": _vector,
        "upper": _vector, "dt": _number, "dead_time_s": _number, "align_bound_rad": _number,
        "ramp_s": _number, "max_joint_speed": _number, "table_top": _optional_number,
        "boot": _text, "ack_t": _number, "dwell": _number, "rejected": _counters,
        "contact_source": _text,  # optional: where the robot's contact estimate comes from
    },
    # robot → leader: a hello or command was refused; `code` says why, `reason` in words
    "refuse": {"code": _text, "reason": _text},
    # leader → robot, every tick: the joint targets and the gripper
    "cmd": {"q": _vector, "qd": _vector, "qdd": _vector, "grip": _number},
    # robot → leader, every robot step: the state, and the newest command it has applied
    "state": {
        "q": _vector, "qd": _vector, "tcp": _vector, "tcp_vel": _vector, "contact": _vector,
        "mode": _text, "align": _number, "ack_seq": _count, "ack_t": _number,
        "dwell": _number, "boot": _text,
    },
}
_HEADER = {"v", "k", "seq", "t"}
OPTIONAL: dict[str, frozenset[str]] = {"welcome": frozenset({"contact_source"})}


@dataclass(frozen=True)
class Message:
    kind: str
    seq: int
    t: float
    fields: dict[str, Any]

    def __getitem__(self, key: str) -> Any:
        return self.fields[key]

    def vector(self, key: str, length: int | None = None) -> np.ndarray:
        """A vector field (read-only), refused unless it has `length` entries if given."""
        value = np.frombuffer(self.fields[key], dtype="<f8")
        if length is not None and value.size != length:
            raise MessageError("malformed", f"{self.kind}.{key} has {value.size} values, "
                                            f"expected {length}")
        return value


def encode(kind: str, seq: int, t: float, **fields: Any) -> bytes:
    """One message; numpy arrays become float64 bytes. The sender builds only valid ones."""
    body: dict[str, Any] = {"v": VERSION, "k": kind, "seq": seq, "t": t}
    for key, value in fields.items():
        body[key] = np.asarray(value, dtype="<f8").tobytes() \
            if isinstance(value, np.ndarray) else value
    return msgpack.packb(body, use_bin_type=True)


def decode(data: bytes) -> Message:
    """Parse and check one message; every problem is a `MessageError`."""
    if len(data) > MAX_BYTES:
        raise MessageError("oversized", f"{len(data)} bytes (limit {MAX_BYTES})")
    try:
        body = msgpack.unpackb(data, raw=False, strict_map_key=True, max_ext_len=0)
    except Exception as exc:  # msgpack raises several kinds for bad bytes
        raise MessageError(_unpack_failure(data), str(exc) or type(exc).__name__) from None
    if type(body) is not dict:
        raise MessageError("malformed", f"a {type(body).__name__}, not a map")
    version = body.get("v")
    if version != VERSION:
        raise MessageError("version", f"protocol version {version!r}; this side speaks "
                                      f"{VERSION}: run the same acef version on both machines")
    kind, seq, t = body.get("k"), body.get("seq"), body.get("t")
    schema = FIELDS.get(kind) if type(kind) is str else None
    if schema is None:
        raise MessageError("malformed", f"unknown kind {kind!r}")
    if type(seq) is not int or seq < 0 or not _number(t):
        raise MessageError("malformed", f"{kind}: seq must be an integer >= 0, t a finite float")
    optional = OPTIONAL.get(kind, frozenset())
    missing = set(schema) - optional - set(body)
    extra = set(body) - set(schema) - _HEADER
    if missing or extra:
        raise MessageError("malformed", f"{kind}: missing field(s) {sorted(missing)} or "
                                        f"unknown {sorted(map(str, extra))}")
    for key, check in schema.items():
        if key in body and not check(body[key]):
            raise MessageError("malformed", f"{kind}.{key} is mistyped or not finite")
    return Message(kind, seq, t, body)


def _unpack_failure(data: bytes) -> str:
    """`truncated` when the bytes are the start of a valid message, else `malformed`."""
    unpacker = msgpack.Unpacker(raw=False, max_buffer_size=MAX_BYTES, max_ext_len=0)
    unpacker.feed(data)
    try:
        unpacker.unpack()
    except msgpack.OutOfData:
        return "truncated"
    except Exception:  # any other failure of the bytes themselves
        return "malformed"
    return "malformed"  # one whole object, then trailing bytes
