"""The glove on a dexterous hand over loopback UDP: the emulator's stream through the real
reader and the retargeter; a stale stream holds the hand, bad streams get one message."""

from __future__ import annotations

import logging
import time

import numpy as np
import pytest

from acef.devices.hand import GloveReject, UdpJsonGlove
from acef.devices.hand.glove_hand import GloveHand
from acef.emulators.glove import GloveEmulator, GloveFaults
from acef.errors import InputError
from acef.retarget.hand import HandCalibration, HandCalibrationMismatchError, make_retargeter
from acef.robots import get_spec
from acef.robots.model import compile_hand
from acef.robots.spec import FINGERS

OPEN = {f: (0.05, 0.1, 0.05) for f in FINGERS}
FIST = {"thumb": (0.9, 0.6, 0.7)} | {f: (1.45, 1.65, 1.0) for f in FINGERS[1:]}
OPPOSITION = OPEN | {"thumb": (1.0, 0.15, 0.1)}


def pose(t: float) -> dict[str, list[float]]:
    return {f: list(np.asarray(OPEN[f]) + t * np.subtract(FIST[f], OPEN[f])) for f in FINGERS}


class Clock:
    """The sender's clock, which the hand judges staleness on (as a simulation's is)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def rig():
    spec = get_spec("panda-inspire")
    retargeter = make_retargeter(spec.hand, compile_hand(spec),
                                 HandCalibration(OPEN, FIST, OPPOSITION))
    clock = Clock()
    with UdpJsonGlove(port=0) as reader:
        emulator = GloveEmulator(reader.address[1])
        yield GloveHand(reader, retargeter, clock=clock), emulator, reader, clock
        emulator.close()


def send(emulator: GloveEmulator, reader: UdpJsonGlove, clock: Clock, t: float,
         fingers: dict) -> None:
    seen = reader.packets_ok + sum(reader.rejected.values())
    clock.now = t
    emulator.send(t, fingers)
    deadline = time.monotonic() + 1.0
    while reader.packets_ok + sum(reader.rejected.values()) == seen:
        assert time.monotonic() < deadline, "the reader took no packet"
        time.sleep(0.001)


def test_glove_open_and_fist_drive_the_hand_through_udp(rig):
    hand, emulator, reader, clock = rig
    hand_map = hand.retargeter.map
    np.testing.assert_allclose(hand.targets(), hand_map.lower)  # nothing yet: open
    send(emulator, reader, clock, 0.0, pose(1.0))
    np.testing.assert_allclose(hand.targets(), hand_map.upper, atol=np.radians(5))
    assert hand.closure() == pytest.approx(1.0)
    send(emulator, reader, clock, 0.01, pose(0.0))
    np.testing.assert_allclose(hand.targets(), hand_map.lower, atol=np.radians(5))
    assert hand.telemetry()["hand_samples"] == 2


def test_a_stale_stream_holds_the_last_command_and_is_reported(rig, caplog):
    hand, emulator, reader, clock = rig
    send(emulator, reader, clock, 0.0, pose(0.7))
    held = hand.targets().copy()
    clock.now = 0.099
    assert not hand.telemetry()["hand_stale_now"]
    np.testing.assert_array_equal(hand.targets(), held)
    with caplog.at_level(logging.WARNING):
        for k in range(50):  # 100 ms and more without a packet
            clock.now = 0.101 + 0.001 * k
            np.testing.assert_array_equal(hand.targets(), held)  # held, not opened
    assert hand.telemetry() | {"hand_samples": 1} == {
        "hand_samples": 1, "hand_stale_ticks": 50, "hand_stale_gaps": 1, "hand_stale_now": True}
    assert [r.getMessage() for r in caplog.records].count(
        "glove stream stale (the last is 101 ms old, limit 100 ms): the hand holds its last "
        "command") == 1
    send(emulator, reader, clock, 0.2, pose(0.0))  # the stream resumes: the hand follows again
    np.testing.assert_allclose(hand.targets(), hand.retargeter.map.lower, atol=np.radians(5))
    assert not hand.telemetry()["hand_stale_now"]


def test_a_packet_with_a_changed_joint_count_gets_one_message_and_the_hand_holds(rig, caplog):
    hand, emulator, reader, clock = rig
    send(emulator, reader, clock, 0.0, pose(0.5))
    held = hand.targets().copy()
    shorter = pose(1.0) | {"ring": [1.0, 1.0]}
    with caplog.at_level(logging.WARNING):
        for k in range(3):
            send(emulator, reader, clock, 0.01 * (k + 1), shorter)
    assert reader.rejected[GloveReject.JOINT_COUNT] == 3
    messages = [r.getMessage() for r in caplog.records]
    assert len(messages) == 1 and "finger 'ring' now sends 2 joint angles instead of 3" \
        in messages[0]
    clock.now = 0.02
    np.testing.assert_array_equal(hand.targets(), held)


def test_a_calibration_from_another_glove_is_refused_on_the_first_sample(rig):
    hand, emulator, reader, clock = rig
    two_joint_thumb = pose(0.5) | {"thumb": [0.3, 0.3]}
    send(emulator, reader, clock, 0.0, two_joint_thumb)
    with pytest.raises(HandCalibrationMismatchError, match="this glove sends"):
        hand.targets()


def test_emulator_faults_are_counted_by_the_reader(rig):
    _, _, reader, clock = rig
    emulator = GloveEmulator(reader.address[1],
                             faults=GloveFaults(garbage=0.2, nan=0.2, out_of_order=0.2, seed=4))
    for k in range(60):
        send(emulator, reader, clock, 0.01 * k, pose(0.3))
    injected = emulator.injected
    assert reader.rejected[GloveReject.MALFORMED] == injected["garbage"] > 0
    assert reader.rejected[GloveReject.NONFINITE] == injected["nan"] > 0
    assert reader.rejected[GloveReject.OUT_OF_ORDER] == injected["out_of_order"] > 0
    assert reader.packets_ok == 60 - sum(injected.values())
    emulator.close()


def _free_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_guided_calibration_then_the_glove_opened_for_a_hardware_session(tmp_path):
    import contextlib

    from acef.devices.hand import GloveStaleError
    from acef.devices.hand.glove_calibration import calibrate_glove, open_glove_hand

    shown = {"pose": OPEN}
    poses = iter([OPEN, FIST, OPPOSITION])

    def prompt(_text: str) -> None:  # the person takes the pose, then presses Enter
        shown["pose"] = next(poses)
        time.sleep(0.05)

    def source(_t: float) -> dict:
        return {f: list(shown["pose"][f]) for f in FINGERS}

    path = tmp_path / "hand.json"
    with UdpJsonGlove(port=0) as glove, GloveEmulator(glove.address[1], source, 200.0):
        calibration = calibrate_glove(glove, prompt, hold_s=0.2, out=path)
    assert HandCalibration.load(path) == calibration
    np.testing.assert_allclose(calibration.fist["index"], FIST["index"])
    np.testing.assert_allclose(calibration.opposition["thumb"], OPPOSITION["thumb"])

    spec = get_spec("panda-inspire")
    port = _free_port()
    with pytest.raises(InputError, match=f"no hand calibration at .*acef calibrate glove "
                                         f"--port {port}"):
        open_glove_hand(contextlib.ExitStack(), spec, port, tmp_path / "none.json")
    with contextlib.ExitStack() as stack, pytest.raises(GloveStaleError, match="no valid packet"):
        open_glove_hand(stack, spec, port, path, wait_s=0.1)  # nothing streams there
    shown["pose"] = FIST
    with GloveEmulator(port, source, 200.0), contextlib.ExitStack() as stack:
        hand = open_glove_hand(stack, spec, port, path)
        np.testing.assert_allclose(hand.targets(), hand.retargeter.map.upper, atol=np.radians(5))
    other = HandCalibration(OPEN | {"thumb": (0.0, 0.0)}, FIST | {"thumb": (1.0, 0.2)},
                            OPPOSITION | {"thumb": (0.1, 1.0)})
    other.save(path)
    with GloveEmulator(port, source, 200.0), contextlib.ExitStack() as stack, \
            pytest.raises(HandCalibrationMismatchError, match="this glove sends"):
        open_glove_hand(stack, spec, port, path)
