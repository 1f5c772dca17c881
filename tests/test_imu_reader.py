"""Readers against the emulators over real pseudo-terminals: values, faults, staleness, errors."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pytest
import serial
from conftest import eventually

from acef.devices.imu import (
    Bno055Reader,
    DecodeStats,
    ImuError,
    ImuReader,
    ImuSample,
    ImuStaleError,
    PortNotFoundError,
    Reject,
    Wt901Reader,
    open_imu,
    quat,
)
from acef.devices.imu import bno055 as b55
from acef.devices.imu import wt901 as wt
from acef.emulators.imu import (
    Bno055Emulator,
    Bno08xRvcEmulator,
    Faults,
    PtyEmulator,
    Wt901Emulator,
    constant,
)

Q_FIXED = quat.from_euler_zyx(0.7, -0.4, 2.0)
# Worst-case rotation error from each format's quantisation (rad), with a little slack.
QUANT = {"wt901": 2e-4, "bno08x-rvc": 5e-4, "bno055": 4e-4}
EMULATORS: dict[str, Callable[..., PtyEmulator]] = {
    "wt901": Wt901Emulator,
    "bno08x-rvc": Bno08xRvcEmulator,
    "bno055": Bno055Emulator,
}
# A BNO055 reply timeout that a busy machine meets: a reply later than it is a lost sample.
FAST = {"bno055": {"mode_delay_s": 0.0, "reply_timeout_s": 0.2}}


def reader_kw(kind: str) -> dict:
    return dict(FAST.get(kind, {}))


def caught_up(imu: ImuReader, emu: PtyEmulator) -> tuple[DecodeStats, dict[str, int]]:
    """The reader's counters and the emulator's injected faults once the reader has decoded
    all it was sent (after `clear_faults`): the totals agree, however late its thread ran.
    The last pair read if they never agree, for the assertions to show."""
    last: list = []

    def agree() -> bool:
        last[:] = [imu.stats, emu.injected]
        return last[0].total_rejected == sum(last[1].values())

    eventually(agree, timeout=5.0)
    return last[0], last[1]


def follows(imu: ImuReader, emu: PtyEmulator, tolerance: float) -> bool:
    """True once the reader's newest sample is the emulator's last sent orientation (paused)."""
    s, q = imu.latest(), emu.last_orientation
    return s is not None and q is not None and quat.angle_between(tuple(s.quat), q) < tolerance


def gravity_body(q: np.ndarray) -> np.ndarray:
    return np.array(quat.mul(quat.mul(quat.conj(tuple(q)), (0, 0, 0, 9.80665)), tuple(q))[1:])


@pytest.mark.parametrize("kind", EMULATORS)
def test_reader_gets_the_emulated_orientation_within_quantisation(kind: str) -> None:
    samples: list[ImuSample] = []
    with (
        EMULATORS[kind](constant(Q_FIXED), rate_hz=200) as emu,
        open_imu(kind, emu.port, on_sample=samples.append, **reader_kw(kind)) as imu,
    ):
        first = imu.wait_for_sample(1.0)
        assert eventually(lambda: len(samples) >= 10, timeout=2.0)
    # the newest sample when the wait returned: more may have come in since the first
    assert any(s is first for s in samples)
    assert [s.seq for s in samples[:10]] == list(range(1, 11))
    for s in samples:
        assert s.quat.shape == (4,) and abs(np.linalg.norm(s.quat) - 1) < 1e-12
        assert quat.angle_between(tuple(s.quat), Q_FIXED) < QUANT[kind]
        assert s.accel is not None and np.allclose(s.accel, gravity_body(s.quat), atol=0.03)
        if kind != "bno08x-rvc":
            assert s.gyro is not None and np.allclose(s.gyro, 0.0, atol=2e-3)


@pytest.mark.parametrize("kind", EMULATORS)
def test_reader_follows_a_rotating_source(kind: str) -> None:
    with EMULATORS[kind](rate_hz=200) as emu, open_imu(kind, emu.port, **reader_kw(kind)) as imu:
        start = imu.wait_for_sample(1.0)
        # 0.4 rad/s: a quarter of a second of the source's rotation, however long that takes
        assert eventually(
            lambda: quat.angle_between(tuple(start.quat), emu.last_orientation) > 0.1, 5.0
        )
        emu.pause()
        assert eventually(lambda: follows(imu, emu, QUANT[kind]), timeout=2.0)
        end = imu.latest()
        assert end is not None
        # it did rotate, so the check above is not trivially met
        assert quat.angle_between(tuple(start.quat), tuple(end.quat)) > 0.08
        if kind != "bno08x-rvc":  # body rate of the default source: 0.4 rad/s about (.2, .3, 1)
            axis = np.array([0.2, 0.3, 1.0])
            assert np.allclose(end.gyro, 0.4 * axis / np.linalg.norm(axis), atol=3e-3)


FAULT_CASES = [
    ("wt901", Faults(bad_checksum=0.1, seed=1), {"bad_checksum": Reject.CHECKSUM}),
    ("wt901", Faults(truncate=0.1, seed=2), {"truncate": Reject.TRUNCATED}),
    ("wt901", Faults(nan=0.2, seed=3), {"nan": Reject.RANGE}),
    ("bno08x-rvc", Faults(bad_checksum=0.15, seed=4), {"bad_checksum": Reject.CHECKSUM}),
    ("bno08x-rvc", Faults(truncate=0.15, seed=5), {"truncate": Reject.TRUNCATED}),
    ("bno08x-rvc", Faults(nan=0.15, seed=6), {"nan": Reject.RANGE}),
    (
        "bno055",
        Faults(garbage=0.12, truncate=0.12, nan=0.12, error_reply=0.12, seed=7),
        {
            "garbage": Reject.GARBAGE,
            "truncate": Reject.TRUNCATED,
            "nan": Reject.RANGE,
            "error_reply": Reject.DEVICE_ERROR,
        },
    ),
]


@pytest.mark.parametrize(("kind", "faults", "expect"), FAULT_CASES)
def test_injected_faults_are_counted_one_by_one_and_never_passed_on(
    kind: str, faults: Faults, expect: dict[str, Reject]
) -> None:
    samples: list[ImuSample] = []
    # A reply that comes after its timeout would be miscounted: give a busy machine 0.2 s.
    kw = reader_kw(kind) | ({"poll_hz": 250.0, "reply_timeout_s": 0.2} if kind == "bno055" else {})
    with (
        # A streamer starts paused: faults sent before the reader flushed the port would be lost.
        # A BNO055 only answers requests, and the reader's set-up needs answers.
        EMULATORS[kind](constant(Q_FIXED), rate_hz=200, faults=faults).start(
            paused=kind != "bno055"
        ) as emu,
        open_imu(kind, emu.port, on_sample=samples.append, **kw) as imu,
    ):
        emu.resume()
        assert eventually(
            lambda: all(emu.injected[n] >= 3 for n in expect) and len(samples) > 20, 10.0
        ), (emu.injected, len(samples))
        emu.clear_faults()  # let the last faulty run close with clean frames
        stats, injected = caught_up(imu, emu)
    for name, reason in expect.items():
        assert stats.rejected[reason] == injected[name], (name, stats.summary())
    assert stats.total_rejected == sum(injected.values()), stats.summary()
    assert len(samples) > 20
    for s in samples:
        assert quat.angle_between(tuple(s.quat), Q_FIXED) < QUANT[kind]


@pytest.mark.parametrize("kind", ["wt901", "bno08x-rvc"])
def test_mixed_faults_total_matches_and_values_stay_right(kind: str) -> None:
    faults = Faults(garbage=0.08, bad_checksum=0.08, truncate=0.08, nan=0.08, seed=11)
    samples: list[ImuSample] = []
    with (
        EMULATORS[kind](constant(Q_FIXED), rate_hz=200, faults=faults).start(paused=True) as emu,
        open_imu(kind, emu.port, on_sample=samples.append) as imu,
    ):
        emu.resume()
        assert eventually(lambda: sum(emu.injected.values()) >= 20, 10.0), emu.injected
        emu.clear_faults()
        stats, injected = caught_up(imu, emu)
    # Garbage may happen to hold a header and be counted as truncated/checksum: totals match.
    assert stats.total_rejected == sum(injected.values()), (stats.summary(), injected)
    assert stats.rejected[Reject.RANGE] == injected["nan"]
    assert samples and all(
        quat.angle_between(tuple(s.quat), Q_FIXED) < QUANT[kind] for s in samples
    )


@pytest.mark.parametrize("kind", EMULATORS)
def test_stale_is_detected_at_the_configured_age(kind: str) -> None:
    # a limit no thread of a busy machine sleeps through while the emulator streams at 200 Hz
    limit = 0.3
    with (
        EMULATORS[kind](rate_hz=200) as emu,
        open_imu(kind, emu.port, stale_after_s=limit, **reader_kw(kind)) as imu,
    ):
        imu.wait_for_sample(1.0)
        time.sleep(0.1)
        assert not imu.is_stale()
        imu.fresh()
        emu.pause()
        give_up = time.monotonic() + 10 * limit
        while True:  # stale exactly when the newest sample's age passes the limit
            last = imu.latest()
            before = time.monotonic() - last.t
            stale = imu.is_stale()
            after = time.monotonic() - last.t
            if imu.latest() is last:  # no frame still in flight landed in between
                assert stale or before <= limit, (before, after)
                assert not stale or after > limit, (before, after)
            if stale:
                break
            assert time.monotonic() < give_up, "never went stale"
            time.sleep(0.002)
        with pytest.raises(ImuStaleError, match=emu.port) as err:
            imu.fresh()
        assert "limit 300 ms" in str(err.value)
        emu.resume()
        assert eventually(lambda: not imu.is_stale(), timeout=2.0)


def test_port_that_does_not_exist_is_named() -> None:
    with pytest.raises(PortNotFoundError, match="/dev/ttyUSB_acef_missing") as err:
        open_imu("wt901", "/dev/ttyUSB_acef_missing")
    assert "/dev/ttyUSB* and /dev/ttyACM* present" in str(err.value)
    assert isinstance(err.value, FileNotFoundError)


def test_unknown_kind_lists_valid_kinds() -> None:
    with pytest.raises(ValueError, match="bno055, bno08x-rvc, wt901"):
        open_imu("mpu6050", "/dev/null")


def test_wt901_without_quaternion_output_explains_itself() -> None:
    kinds = (wt.ACCEL, wt.GYRO, wt.ANGLE)  # WitMotion's factory output: no 0x59
    with Wt901Emulator(rate_hz=200, kinds=kinds) as emu:
        with open_imu("wt901", emu.port) as imu:
            assert eventually(lambda: len(imu.kinds_seen) == len(kinds), timeout=2.0)
            with pytest.raises(ImuStaleError, match="0x59"):
                imu.wait_for_sample(0.2)
        assert "or pass orientation='angles'" in imu.stale_report(0.1)
        with Wt901Reader(emu.port, orientation="angles") as by_angles:
            by_angles.wait_for_sample(1.0)
            emu.pause()
            # angle frames carry roll, pitch and yaw at 180/32768 °
            assert eventually(lambda: follows(by_angles, emu, 3e-4), timeout=2.0)


def test_bno055_reader_configures_fusion_and_reads_calibration() -> None:
    with Bno055Emulator(calib=0b11100100) as emu:
        assert emu.regs[b55.Reg.OPR_MODE] == b55.Mode.CONFIG
        with Bno055Reader(emu.port, mode_delay_s=0.0, calib_every_s=0.05) as imu:
            imu.wait_for_sample(1.0)
            assert eventually(lambda: imu.calibration is not None, timeout=2.0)
            assert emu.regs[b55.Reg.OPR_MODE] == b55.Mode.NDOF
            assert emu.regs[b55.Reg.UNIT_SEL] == 0
        assert imu.calibration == b55.CalibStatus(system=3, gyro=2, accel=1, mag=0)


def test_bno055_left_in_config_mode_yields_no_samples() -> None:
    with (
        Bno055Emulator() as emu,
        Bno055Reader(emu.port, mode=b55.Mode.CONFIG, mode_delay_s=0.0) as imu,
    ):
        # all-zero quaternions are rejected, never passed on
        assert eventually(lambda: imu.stats.rejected[Reject.RANGE] > 3, timeout=2.0)
        with pytest.raises(ImuStaleError, match="bno055"):
            imu.wait_for_sample(0.15)


def test_bno055_wrong_chip_id_refuses_to_open() -> None:
    emu = Bno055Emulator()
    emu.regs[b55.Reg.CHIP_ID] = 0x42
    with emu, pytest.raises(ImuError, match="chip id 0x42"):
        Bno055Reader(emu.port, mode_delay_s=0.0).open()


def test_bno055_silent_sensor_times_out_with_a_hint() -> None:
    with Bno055Emulator() as emu:
        emu.pause()
        with pytest.raises(ImuError, match="no reply"):
            Bno055Reader(emu.port, reply_timeout_s=0.01).open()


def test_bno055_emulator_speaks_the_register_protocol() -> None:
    with Bno055Emulator() as emu, serial.Serial(emu.port, 115200, timeout=0.5) as port:

        def ask(request: bytes, n: int) -> bytes:
            port.write(request)
            return port.read(n)

        assert ask(b55.encode_read(b55.Reg.CHIP_ID, 4), 6) == bytes.fromhex("BB 04 A0 FB 32 0F")
        assert ask(b55.encode_write(b55.Reg.OPR_MODE, b"\x0c"), 2) == bytes.fromhex("EE 01")
        assert emu.regs[b55.Reg.OPR_MODE] == 0x0C
        assert ask(b55.encode_write(b55.Reg.CHIP_ID, b"\x00"), 2) == bytes.fromhex("EE 05")
        assert ask(b55.encode_read(0x7F, 2), 2) == bytes.fromhex("EE 04")
        assert ask(b"\x42", 2) == bytes.fromhex("EE 06")
        reply = ask(b55.encode_read(b55.Reg.QUA_DATA, 8), 10)  # NDOF now: live quaternion
        q = b55.decode_quaternion(reply[2:])
        assert reply[:2] == b"\xbb\x08" and q is not None


def test_wrong_sensor_kind_is_reported_as_unframed_bytes() -> None:
    with Bno08xRvcEmulator(rate_hz=200) as emu, open_imu("wt901", emu.port) as imu:
        assert eventually(lambda: imu.stats.bytes_skipped > 0, timeout=2.0)
        with pytest.raises(ImuStaleError, match="never form a wt901 frame"):
            imu.wait_for_sample(0.15)


@pytest.mark.parametrize("kind", EMULATORS)
def test_a_slow_start_holds_the_first_sample_back_from_the_open(kind: str) -> None:
    with EMULATORS[kind](constant(Q_FIXED), rate_hz=200, start_delay_s=0.4) as emu:
        time.sleep(0.1)
        assert emu.opened_at is None  # nobody opened the port yet
        with open_imu(kind, emu.port, **reader_kw(kind)) as imu:
            assert eventually(lambda: emu.opened_at is not None, timeout=1.0)
            with pytest.raises(ImuStaleError, match="no valid sample"):
                imu.wait_for_sample(0.1)
            first = imu.wait_for_sample(2.0)
    assert quat.angle_between(tuple(first.quat), Q_FIXED) < QUANT[kind]
