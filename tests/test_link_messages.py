"""The link's wire format: exact round trips, and every bad message refused with its reason."""

from __future__ import annotations

import contextlib
import math
import os
import pickle

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acef.link.messages import MAX_BYTES, VERSION, MessageError, decode, encode

Q = np.array([0.1, -0.7853981633974483, 1e-12, -2.0, 0.0, 1.5707963267948966, 0.785])


def _cmd(**overrides) -> dict:
    body = {"v": VERSION, "k": "cmd", "seq": 3, "t": 12.5, "q": Q.tobytes(),
            "qd": np.zeros(7).tobytes(), "qdd": np.zeros(7).tobytes(), "grip": 0.25}
    body.update(overrides)
    return body


def test_a_command_round_trips_exactly():
    msg = decode(encode("cmd", 3, 12.5, q=Q, qd=-Q, qdd=2 * Q, grip=0.25))
    assert (msg.kind, msg.seq, msg.t, msg["grip"]) == ("cmd", 3, 12.5, 0.25)
    assert msg.vector("q", 7).tolist() == Q.tolist()  # bit-exact, not rounded
    assert msg.vector("qd", 7).tolist() == (-Q).tolist()
    with pytest.raises(MessageError, match="expected 6") as err:
        msg.vector("q", 6)
    assert err.value.reason == "malformed"


def test_a_welcome_carries_optional_and_nested_fields():
    fields = dict(robot="panda", joints=["j1", "j2"], home=Q[:2], q=Q[:2], lower=-Q[:2],
                  upper=Q[:2], dt=0.001, dead_time_s=0.1, align_bound_rad=0.1, ramp_s=0.5,
                  max_joint_speed=2.5, table_top=None, boot="ab12", ack_t=1.0, dwell=0.0,
                  rejected={"malformed": 2})
    msg = decode(encode("welcome", 0, 1.0, **fields))
    assert msg["table_top"] is None and msg["joints"] == ["j1", "j2"]
    assert msg["rejected"] == {"malformed": 2}
    assert "contact_source" not in msg.fields  # optional: a server of before leaves it out
    named = decode(encode("welcome", 0, 1.0, **fields, contact_source="flange sensor"))
    assert named["contact_source"] == "flange sensor"
    with pytest.raises(MessageError, match="contact_source") as err:
        decode(encode("welcome", 0, 1.0, **fields, contact_source=3.0))
    assert err.value.reason == "malformed"
    with pytest.raises(MessageError, match="robot"):  # only the optional one may be missing
        decode(encode("welcome", 0, 1.0, **{k: v for k, v in fields.items() if k != "robot"}))


def _packed(body) -> bytes:
    return msgpack.packb(body, use_bin_type=True)


class Exploit:
    def __reduce__(self):
        return (open, ("/tmp/acef-link-pickle-ran", "w"))


@pytest.mark.parametrize(("data", "reason"), [
    (b"\xc1", "malformed"),  # a byte msgpack never uses
    (b"", "truncated"),
    (_packed(_cmd())[:-9], "truncated"),
    (_packed(_cmd()) + b"\x00", "malformed"),  # trailing bytes
    (_packed([1, 2, 3]), "malformed"),  # not a map
    (_packed({**_cmd(), "v": VERSION + 1}), "version"),
    (_packed({k: v for k, v in _cmd().items() if k != "v"}), "version"),
    (_packed({**_cmd(), "k": "launch"}), "malformed"),
    (_packed({**_cmd(), "seq": -1}), "malformed"),
    (_packed({**_cmd(), "seq": True}), "malformed"),  # a bool is not a sequence number
    (_packed({**_cmd(), "t": math.nan}), "malformed"),
    (_packed({k: v for k, v in _cmd().items() if k != "qdd"}), "malformed"),  # missing
    (_packed({**_cmd(), "extra": 1}), "malformed"),  # unknown field
    (_packed({**_cmd(), "q": Q.tolist()}), "malformed"),  # a list, not float64 bytes
    (_packed({**_cmd(), "q": Q.tobytes()[:-3]}), "malformed"),  # not whole float64s
    (_packed({**_cmd(), "q": np.array([0.0, math.inf]).tobytes()}), "malformed"),
    (_packed({**_cmd(), "q": np.array([math.nan, 0.0]).tobytes()}), "malformed"),
    (_packed({**_cmd(), "grip": math.inf}), "malformed"),
    (_packed({**_cmd(), "grip": "half"}), "malformed"),
    (_packed({**_cmd(), "q": np.zeros(33).tobytes()}), "malformed"),  # longer than any arm
    (_packed({**_cmd(), "q": b"\x00" * (MAX_BYTES + 8)}), "oversized"),
    (_packed(msgpack.ExtType(1, b"x")), "malformed"),
    (pickle.dumps(Exploit()), "malformed"),
])
def test_bad_messages_are_refused_with_their_reason(data, reason):
    with pytest.raises(MessageError) as err:
        decode(data)
    assert err.value.reason == reason, err.value


def test_a_pickle_is_never_run():
    path = "/tmp/acef-link-pickle-ran"
    if os.path.exists(path):
        os.remove(path)
    with pytest.raises(MessageError):
        decode(pickle.dumps(Exploit()))
    assert not os.path.exists(path)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_any_bytes_decode_or_are_refused_never_crash(data):
    try:
        decode(data)
    except MessageError as exc:
        assert exc.reason in ("malformed", "truncated", "oversized", "version")


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from(["v", "k", "seq", "t", "q", "qd", "qdd", "grip"]),
                       st.one_of(st.integers(-2, 2), st.floats(), st.text(max_size=4),
                                 st.binary(max_size=64), st.none(), st.booleans()),
                       max_size=8))
def test_near_miss_maps_are_refused_never_crash(body):
    with contextlib.suppress(MessageError):  # anything else fails the test
        decode(_packed({"v": VERSION, **body}))
