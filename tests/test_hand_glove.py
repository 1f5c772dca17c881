"""Glove: UDP JSON on loopback, validation and staleness, closure metric → gripper command."""

from __future__ import annotations

import json
import math
import socket
import time
from collections.abc import Iterator

import numpy as np
import pytest

from acef.devices.hand import (
    FINGERS,
    GloveCalibration,
    GloveInput,
    GloveReject,
    GloveSample,
    GloveStaleError,
    UdpJsonGlove,
    encode_packet,
    parse_packet,
)

JOINTS = {"thumb": 2, "index": 3, "middle": 3, "ring": 3, "pinky": 3}
OPEN = {f: [0.0] * n for f, n in JOINTS.items()}
CLOSED = {f: [1.2] * n for f, n in JOINTS.items()}


def hand(level: float) -> dict[str, list[float]]:
    return {f: [level * 1.2] * n for f, n in JOINTS.items()}


@pytest.fixture
def glove() -> Iterator[tuple[UdpJsonGlove, socket.socket]]:
    with (
        UdpJsonGlove(port=0, stale_after_s=0.05) as g,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx,
    ):
        yield g, tx


def send(g: UdpJsonGlove, tx: socket.socket, payload: bytes) -> None:
    tx.sendto(payload, g.address)


def settle(g: UdpJsonGlove, total: int, timeout: float = 1.0) -> None:
    deadline = time.monotonic() + timeout
    while g.packets_ok + sum(g.rejected.values()) < total and time.monotonic() < deadline:
        time.sleep(0.002)


def test_listens_on_loopback_only_and_reads_packets(glove) -> None:
    g, tx = glove
    assert g.address[0] == "127.0.0.1"
    send(g, tx, encode_packet(1.0, hand(0.25)))
    settle(g, 1)
    s = g.fresh()
    assert s.t_device == 1.0
    assert list(s.fingers) == list(FINGERS)
    assert np.allclose(s.fingers["index"], [0.3, 0.3, 0.3])
    assert s.vector().shape == (14,)


def test_bad_packets_are_counted_by_reason_and_never_published(glove) -> None:
    g, tx = glove
    send(g, tx, encode_packet(1.0, hand(0.5)))
    settle(g, 1)
    missing = hand(0.1)
    del missing["pinky"]
    wrong_len = hand(0.1) | {"index": [0.1, 0.1]}
    bad = {
        GloveReject.MALFORMED: [b"\xff\xfe not json", b"[1, 2, 3]"],
        GloveReject.SCHEMA: [
            encode_packet(2.0, missing),
            json.dumps({"t": True, "fingers": hand(0.1)}).encode(),
            json.dumps({"t": 2.0, "fingers": hand(0.1) | {"ring": ["a", 1, 2]}}).encode(),
        ],
        GloveReject.JOINT_COUNT: [encode_packet(2.0, wrong_len)],  # changed since the first
        GloveReject.NONFINITE: [
            encode_packet(2.0, hand(0.1) | {"thumb": [math.nan, 0.0]}),
            b'{"t": Infinity, "fingers": {}}'.replace(b"{}", json.dumps(hand(0.1)).encode()),
        ],
        GloveReject.RANGE: [encode_packet(2.0, hand(0.1) | {"middle": [0.0, 4.0, 0.0]})],
        GloveReject.OUT_OF_ORDER: [encode_packet(0.5, hand(0.1)), encode_packet(1.0, hand(0.1))],
    }
    for payloads in bad.values():
        for p in payloads:
            send(g, tx, p)
    settle(g, 1 + sum(map(len, bad.values())))
    assert {r: g.rejected[r] for r in bad} == {r: len(p) for r, p in bad.items()}
    assert g.packets_ok == 1
    assert np.allclose(g.latest().fingers["index"], 0.6)  # still the one good packet
    assert "finger 'index' now sends 2 joint angles instead of 3" in g.problem
    send(g, tx, encode_packet(-5.0, hand(0.0)))  # far back in time: the sender restarted
    settle(g, 2 + sum(map(len, bad.values())))
    assert g.packets_ok == 2 and g.latest().t_device == -5.0


def test_stale_at_the_configured_age(glove) -> None:
    g, tx = glove
    with pytest.raises(GloveStaleError, match="no valid packet"):
        g.fresh()
    send(g, tx, encode_packet(1.0, hand(0.2)))
    settle(g, 1)
    t_last = g.latest().t
    while True:  # stale exactly when the one packet's age passes the 50 ms limit
        before = time.monotonic() - t_last
        stale = g.is_stale()
        after = time.monotonic() - t_last
        assert stale or before <= 0.05, (before, after)
        assert not stale or after > 0.05, (before, after)
        if stale:
            break
        time.sleep(0.001)
    with pytest.raises(GloveStaleError, match="ok=1"):
        g.fresh()


def test_closure_metric_drives_the_gripper_and_keeps_the_angles(glove) -> None:
    g, tx = glove
    gin = GloveInput(g, GloveCalibration(OPEN, CLOSED))
    assert gin.read() is None  # nothing received yet
    for i, level in enumerate([0.0, 0.5, 1.0, 1.3, -0.2]):
        send(g, tx, encode_packet(float(i), hand(level)))
        settle(g, i + 1)
        cmd = gin.read()
        assert cmd is not None
        assert cmd.gripper == pytest.approx(min(1.0, max(0.0, level)))
        assert np.allclose(cmd.finger_angles, level * 1.2)
    time.sleep(0.06)
    assert gin.read() is None  # stale glove: no command rather than an old one


def test_closure_uses_selected_fingers_and_skips_joints_that_do_not_move() -> None:
    closed = {f: [1.0] * n for f, n in JOINTS.items()} | {"index": [1.0, 1.0, 0.0]}
    cal = GloveCalibration(OPEN, closed)
    angles = {f: np.zeros(n) for f, n in JOINTS.items()}
    angles["index"] = np.array([0.5, 1.0, 0.7])  # third joint has no calibrated travel
    s = GloveSample(0.0, time.monotonic(), angles)
    gin = GloveInput(_Static(s), cal, fingers=["index"])
    assert gin.closure(s) == pytest.approx(0.75)
    assert gin.read().gripper == pytest.approx(0.75)
    assert GloveInput(_Static(s), cal).closure(s) == pytest.approx(1.5 / 13)
    with pytest.raises(ValueError, match="subset"):
        GloveInput(_Static(s), cal, fingers=["toe"])
    cal2 = GloveCalibration.from_samples([s, s], [s])
    with pytest.raises(ValueError, match="moves enough"):
        GloveInput(_Static(s), cal2)


def test_parse_packet_is_pure_and_strict() -> None:
    ok = parse_packet(encode_packet(3.0, hand(0.5)), JOINTS)
    assert not isinstance(ok, GloveReject)
    t, fingers = ok
    assert t == 3.0 and fingers["thumb"].shape == (2,)
    assert parse_packet(b'{"t": 1, "fingers": 5}') is GloveReject.SCHEMA
    assert parse_packet(b"[[[[" * 10) is GloveReject.MALFORMED


class _Static:
    """A GloveSource that always holds one fresh sample (for the metric alone)."""

    def __init__(self, s: GloveSample) -> None:
        self.s = s

    def latest(self) -> GloveSample:
        return self.s

    def is_stale(self, max_age_s: float | None = None) -> bool:
        return False
