"""`acef doctor --robot-ip` against the emulated xArm controller (the real SDK, real sockets)."""

from __future__ import annotations

from acef.cli.main import main
from acef.devices import doctor
from acef.emulators.process import EmulatorProcess, loopback_host


def _by_name(checks: list[doctor.Check]) -> dict[str, doctor.Check]:
    return {c.name: c for c in checks}


def test_robot_checks_report_firmware_mode_and_an_error_with_its_fix(capsys):
    host = loopback_host(30003)
    with EmulatorProcess("acef.emulators.xarm:XArmEmulator", spec="xarm6",
                         host=host) as emu:
        port = emu.address["control_port"]
        healthy = _by_name(doctor.check_xarm(host, port))
        emu.call("raise_error", 31)
        emu.call("raise_warning", 12)
        faulty = _by_name(doctor.check_xarm(host, port))
        assert main(["doctor", "--robot-ip", host, "--robot-port", str(port)]) == 1
        assert emu.call("status")["enabled"] is False  # read-only: nothing was enabled
    assert healthy["robot commands"].status == "ok" and healthy["robot report"].status == "ok"
    assert healthy["robot firmware"].data == {"axis": 6, "firmware": [2, 5, 0]}
    assert "state 4 (stopped)" in healthy["robot mode"].detail
    assert healthy["robot errors"].status == "ok" and "robot warnings" not in healthy
    error = faulty["robot errors"]
    assert error.status == "fail" and "C31" in error.detail and "free it" in error.fix
    assert faulty["robot warnings"].status == "warn" and "W12" in faulty["robot warnings"].detail
    source = healthy["robot contact source"]
    assert source.status == "ok" and "momentum observer" in source.detail
    out = capsys.readouterr().out
    assert "[fail] robot errors: controller error C31" in out
    assert "robot contact source: momentum observer on the reported joint torques" in out


def test_an_unreachable_robot_fails_with_the_fix():
    host = loopback_host(30003)  # nothing listens there
    checks = doctor.check_xarm(host, None)
    assert [c.name for c in checks] == ["robot commands"]
    assert checks[0].status == "fail" and f"ping {host}" in checks[0].fix


def test_ur_checks_read_the_rtde_stream_and_name_a_protective_stop_with_its_fix():
    """The real ur_rtde receive interface on the emulated controller's RTDE stream."""
    import pytest

    pytest.importorskip("rtde_receive")
    host = loopback_host(30004)
    with EmulatorProcess("acef.emulators.ur:UREmulator", spec="ur5e", host=host) as emu:
        healthy = _by_name(doctor.check_ur(host))
        emu.call("protective_stop")
        stopped = _by_name(doctor.check_ur(host))
    assert healthy["robot rtde"].status == "ok" and healthy["robot mode"].status == "ok"
    assert healthy["robot safety"].status == "ok" and healthy["robot safety"].detail == "normal"
    source = healthy["robot contact source"]
    assert "actual_TCP_force" in source.detail and len(source.data["tcp_force_N"]) == 3
    safety = stopped["robot safety"]
    assert safety.status == "fail" and safety.detail == "protective stop"
    assert "unlock the protective stop" in safety.fix
    assert [c.status for c in doctor.check_ur(loopback_host(30004))] == ["fail"]  # nobody there
