"""`acef doctor`: check the install and the hardware, and say how to fix what is wrong.

Each check is a `Check` with status ok / warn / fail and, unless ok, the exact fix. Checks that
need hardware run only when given a port. The leader checks are nearly read-only: the loop-rate
check puts the motors in current control at zero current (what `teleop` does at start-up) for
about a second, then turns torque off.
"""

from __future__ import annotations

import glob
import importlib
import json
import os
import re
import socket
import subprocess
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Literal

import numpy as np

from acef.devices.calibration import CalibrationError, load_calibration
from acef.devices.commands import calibrate_command, doctor_command
from acef.devices.dynamixel import control_table as ct
from acef.devices.dynamixel.bus import (
    BusError,
    DynamixelBus,
    check_latency_timer,
    latency_timer_path,
)
from acef.errors import DeviceError
from acef.feedback.spring import FeedbackConfig
from acef.leader.arm import LeaderArm
from acef.leader.capacity import workspace_capacity

Status = Literal["ok", "warn", "fail"]

PACKAGES = ("numpy", "mujoco", "mink", "dynamixel-sdk", "pyserial", "xarm-python-sdk",
            "ur-rtde")
RENDER_BACKENDS = ("egl", "osmesa")
RENDER_TIMEOUT_S = 60.0
MIN_LOOP_HZ = 400.0  # the haptic loop's floor; FACTR refuses below 500 Hz
MAX_FAILED_READS = 0.01  # the driver rides out isolated lost replies; more is a bad bus
# Likeliest first: ours (4 Mbps), the usual alternatives, then the factory default (57600).
BAUD_ORDER = (4_000_000, 1_000_000, 2_000_000, 3_000_000, 57_600, 115_200, 4_500_000, 9_600)
_PING_TRIES = 2
_PING_LATENCY_MS = 5
_RENDER_PROBE = (
    "import mujoco\n"
    "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"0.1\"/>"
    "</worldbody></mujoco>')\n"
    "r = mujoco.Renderer(m, 16, 16)\n"
    "r.update_scene(mujoco.MjData(m))\n"
    "r.render()\n"
    "r.close()\n"
)
_LATENCY_UDEV = (
    'ACTION=="add", SUBSYSTEM=="usb-serial", DRIVER=="ftdi_sio", ATTR{latency_timer}="1"'
)


@dataclass
class Check:
    """One finding: ``fix`` is what to run or do, empty when ok; ``data`` is for JSON."""

    name: str
    status: Status
    detail: str
    fix: str = ""
    data: dict[str, Any] = field(default_factory=dict)


def run_doctor(
    leader_port: str | None = None,
    imu_port: str | None = None,
    imu_kind: str | None = None,
    *,
    leader_ids: Sequence[int] = (1, 2, 3),
    leader_baud: int = 4_000_000,
    rate_seconds: float = 1.0,
    calibration_path: str | Path | None = None,
    render: bool = True,
    robot_ip: str | None = None,
    robot_port: int | None = None,
    robot_kind: str = "xarm",
) -> list[Check]:
    """All checks, in the order a user should fix them (a failed leader port skips the rest).
    `robot_kind`: the controller at `robot_ip`, "xarm" or "ur"."""
    checks = [check_python(), *check_packages()]
    if render:
        checks.append(check_render())
    checks.append(check_serial_ports())
    checks.append(check_calibration(calibration_path, leader_port))
    checks.append(check_leader_capacity())
    if leader_port is not None:
        checks.extend(check_leader(leader_port, leader_ids, leader_baud, rate_seconds))
    if imu_port is not None:
        checks.append(check_imu(imu_port, imu_kind))
    if robot_ip is not None:
        checks.extend(check_ur(robot_ip) if robot_kind == "ur"
                      else check_xarm(robot_ip, robot_port))
    return checks


# ----------------------------------------------------------------------------- software
def check_python() -> Check:
    v = sys.version_info
    version = f"{v.major}.{v.minor}.{v.micro}"
    if (v.major, v.minor) == (3, 11):
        return Check("python", "ok", f"Python {version} ({sys.executable})")
    return Check("python", "fail", f"Python {version}; acef is built and tested on 3.11",
                 "create the venv with Python 3.11: make PY=/path/to/python3.11 venv")


def _pins() -> dict[str, str]:
    """Pinned versions from acef's own metadata, by normalised name."""
    pins = {}
    for req in metadata.requires("acef") or []:
        m = re.match(r"^([A-Za-z0-9_.-]+)\s*==\s*([^;\s]+)", req)
        if m and "extra ==" not in req:
            pins[_norm(m.group(1))] = m.group(2)
    return pins


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def check_packages(names: Sequence[str] = PACKAGES) -> list[Check]:
    """Installed versions against acef's pins; a missing one fails, another version warns."""
    pins = _pins()
    out = []
    for name in names:
        pin = pins.get(_norm(name))
        spec = f"{name}=={pin}" if pin else name
        try:
            version = metadata.version(name)
        except metadata.PackageNotFoundError:
            out.append(Check(name, "fail", "not installed", f"pip install '{spec}'"))
            continue
        if pin and version != pin:
            fix = f"pip install '{spec}'"
            if name == "mujoco":
                fix = f"pip uninstall -y mujoco && {fix}  (the 4.x package is split)"
            out.append(Check(name, "warn", f"{version} installed, acef is pinned to {pin}", fix,
                             {"version": version, "pin": pin}))
        else:
            out.append(Check(name, "ok", version, data={"version": version}))
    return out


def _probe_renderers(backends: Sequence[str | None]) -> dict[str | None, str]:
    """Try an offscreen mujoco.Renderer per MUJOCO_GL value, each in a child process (a broken
    GL stack can crash the interpreter, and the backend is fixed at import); '' means it worked.
    """
    procs = {}
    for backend in backends:
        env = dict(os.environ)
        if backend is not None:
            env["MUJOCO_GL"] = backend
        procs[backend] = subprocess.Popen([sys.executable, "-c", _RENDER_PROBE], env=env,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                          text=True)
    results = {}
    for backend, proc in procs.items():
        try:
            _, err = proc.communicate(timeout=RENDER_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            results[backend] = f"timed out after {RENDER_TIMEOUT_S:.0f} s"
            continue
        lines = [ln for ln in err.strip().splitlines() if ln.strip()]
        results[backend] = "" if proc.returncode == 0 else (lines[-1] if lines else
                                                             f"exit code {proc.returncode}")
    return results


def check_render() -> Check:
    """Whether offscreen rendering works as configured; if not, which MUJOCO_GL would."""
    current = os.environ.get("MUJOCO_GL") or None
    others = [b for b in RENDER_BACKENDS if b != current]
    results = _probe_renderers([current, *others])
    label = f"MUJOCO_GL={current}" if current else "MUJOCO_GL unset"
    probes = {k or "unset": v or "ok" for k, v in results.items()}
    data: dict[str, Any] = {"MUJOCO_GL": current, "probes": probes}
    if not results[current]:
        return Check("render", "ok", f"{label}: offscreen mujoco.Renderer works", data=data)
    working = [b for b in others if not results[b]]
    detail = f"{label}: offscreen mujoco.Renderer failed: {results[current]}"
    if working:
        fix = f"export MUJOCO_GL={working[0]}  (tested here: it works)"
    else:
        fix = ("sudo apt-get install libegl1 libegl-mesa0 libosmesa6 libgl1 libglx-mesa0, then "
               "export MUJOCO_GL=egl (GPU/Mesa) or MUJOCO_GL=osmesa (software)")
    return Check("render", "warn", detail, fix, data)


# ------------------------------------------------------------------------ serial, files
def serial_ports(dev: str = "/dev") -> list[str]:
    """USB serial adapters present (U2D2 and most IMU adapters) under `dev`."""
    return sorted(glob.glob(f"{dev}/ttyUSB*") + glob.glob(f"{dev}/ttyACM*"))


def _port_listing() -> str:
    return ", ".join(serial_ports()) or "none"


def check_serial_ports(dev: str = "/dev") -> Check:
    """`dev` is the device directory (another one in tests, to know what is plugged in)."""
    ports = serial_ports(dev)
    by_id = {os.path.realpath(p): os.path.basename(p)
             for p in glob.glob(f"{dev}/serial/by-id/*")}
    data = {"ports": ports, "by_id": {p: by_id.get(p, "") for p in ports}}
    if not ports:
        return Check("serial ports", "warn", f"no {dev}/ttyUSB* or {dev}/ttyACM* present",
                     "plug in the U2D2 / IMU adapter and check `dmesg | tail` for the device "
                     "name (on WSL attach it with usbipd)", data)
    denied = [p for p in ports if not os.access(p, os.R_OK | os.W_OK)]
    names = ", ".join(f"{p} ({by_id[p]})" if p in by_id else p for p in ports)
    if denied:
        return Check("serial ports", "fail", f"{names}; no read/write permission on "
                     f"{', '.join(denied)}",
                     "sudo usermod -aG dialout $USER, then log out and back in", data)
    return Check("serial ports", "ok", names, data=data)


def check_calibration(path: str | Path | None = None, port: str | None = None) -> Check:
    try:
        cal = load_calibration(path, port)
    except CalibrationError as exc:
        status: Status = "warn" if isinstance(exc, FileNotFoundError) else "fail"
        return Check("leader calibration", status, str(exc), calibrate_command(port))
    return Check("leader calibration", "ok",
                 f"{cal.leader_spec}, motors {list(cal.ids)}, directions "
                 f"{list(cal.directions)}, created {cal.created or '?'}",
                 data=cal.to_dict())


def check_leader_capacity(arm: LeaderArm | None = None,
                          cue_cap: float = FeedbackConfig.max_force) -> Check:
    """The force the leader (default: the packaged spec) can render at its tip in every
    direction over the working volume, from its motors' torque limit; a cue cap above the
    median capacity clips the cue over most of the volume, so it warns."""
    arm = arm if arm is not None else LeaderArm()
    cap = workspace_capacity(arm)
    clipped = cap.fraction_below(cue_cap)
    detail = (f"min {cap.minimum:.1f} N, median {cap.median:.1f} N over the workspace (XM430 "
              f"at its torque limit {cap.torque_limit:g} N·m); the {cue_cap:g} N cue cap "
              f"exceeds it at {clipped:.0%} of the poses")
    data = {"min_N": cap.minimum, "p5_N": cap.p5, "median_N": cap.median,
            "worst_tip_m": cap.worst_tip.tolist(), "torque_limit_Nm": cap.torque_limit,
            "cue_cap_N": cue_cap, "clipped_fraction": clipped, "poses": cap.poses}
    if cue_cap > cap.median:
        return Check("leader tip force capacity", "warn", detail,
                     f"lower the cue cap (FeedbackConfig.max_force) to {cap.median:.1f} N or "
                     "less, or raise [motor] torque_limit in the leader spec (at most its "
                     "stall_torque, at the cost of motor heat)", data)
    return Check("leader tip force capacity", "ok", detail, data=data)


# -------------------------------------------------------------------------------- leader
def _open_bus(port: str, ids: Sequence[int], baud: int,
              latency_ms: float | None = None) -> DynamixelBus:
    bus = DynamixelBus(port, ids, baud=baud, latency_policy="warn", latency_ms=latency_ms)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the latency check reports it
        return bus.connect()


def _find_motors(port: str, ids: Sequence[int], bauds: Sequence[int],
                 latency_ms: int | None) -> tuple[int | None, dict[int, int]]:
    """The first baud rate at which any expected motor answers, and {id: model} there.

    Pings wait at least ``_PING_LATENCY_MS`` of adapter latency: a busy host answering late
    must not read as a missing motor (a miss costs ~2×latency, a few ms, at wrong rates).
    """
    latency = max(latency_ms or 0, _PING_LATENCY_MS)
    for baud in bauds:
        try:
            bus = _open_bus(port, ids, baud, latency)
        except BusError:
            continue  # this adapter cannot do this rate
        try:
            found = {i: m for i in ids if (m := bus.ping(i, tries=_PING_TRIES)) is not None}
        finally:
            bus.close()
        if found:
            return baud, found
    return None, {}


def check_leader(port: str, ids: Sequence[int] = (1, 2, 3), baud: int = 4_000_000,
                 rate_seconds: float = 1.0) -> list[Check]:
    """Port, USB latency timer, motors (IDs, models, baud rate) and the achieved loop rate."""
    if not os.path.exists(port):
        return [Check("leader port", "fail", f"{port} does not exist",
                      f"run `{doctor_command(leader='PORT')}` with one of the present ports "
                      f"({_port_listing()}), or plug in the U2D2 and check `dmesg | tail`")]
    checks = [Check("leader port", "ok", port)]
    info = check_latency_timer(port)
    if info.latency_ms is None:
        checks.append(Check("leader latency timer", "ok", info.message))
    elif info.ok:
        checks.append(Check("leader latency timer", "ok", f"{info.latency_ms} ms",
                            data={"latency_ms": info.latency_ms}))
    else:
        checks.append(Check(
            "leader latency timer", "fail",
            f"{info.latency_ms} ms: caps the loop near {1000.0 / info.latency_ms:.0f} Hz",
            f"echo 1 | sudo tee {latency_timer_path(port)}  (to keep it "
            f"across replugs: add the udev rule '{_LATENCY_UDEV}' to "
            "/etc/udev/rules.d/99-acef-ftdi.rules)",
            {"latency_ms": info.latency_ms}))
    bauds = [baud, *(b for b in BAUD_ORDER if b != baud)]
    found_baud, found = _find_motors(port, ids, bauds, info.latency_ms)
    data: dict[str, Any] = {"baud": found_baud, "motors": found}
    if found_baud is None:
        checks.append(Check(
            "leader motors", "fail",
            f"no motor with ID {list(ids)} answers on {port} at any baud rate",
            "check the 12 V supply, the U2D2's TTL connector and the daisy-chain cables; "
            "find the motors' IDs and baud rate with DYNAMIXEL Wizard 2.0 (set IDs 1, 2, 3)",
            data))
        return checks
    listing = ", ".join(f"ID {i}: model {m}" for i, m in found.items())
    missing = [i for i in ids if i not in found]
    wrong = [i for i, m in found.items() if m != ct.MODEL_NUMBER]
    if wrong:
        checks.append(Check("leader motors", "fail", f"{listing} at {found_baud} baud",
                            f"motor(s) {wrong} are not XM430-W350-R (model {ct.MODEL_NUMBER}); "
                            "the torque model is calibrated for that motor", data))
        return checks
    if missing:
        checks.append(Check("leader motors", "fail",
                            f"{listing} at {found_baud} baud; motor(s) {missing} do not answer",
                            "check the daisy-chain cable to the missing motor(s) and their IDs "
                            "(two motors with the same ID garble each other) in DYNAMIXEL "
                            "Wizard 2.0", data))
        return checks
    if found_baud != baud:
        checks.append(Check("leader motors", "warn", f"{listing} at {found_baud} baud",
                            f"set Baud Rate (address 8) of every motor to {baud} "
                            "(value 6 = 4 Mbps) in DYNAMIXEL Wizard 2.0, or pass the baud rate "
                            f"{found_baud} to teleop", data))
    else:
        checks.append(Check("leader motors", "ok", f"{listing} at {found_baud} baud",
                            data=data))
    checks.append(check_loop_rate(port, ids, found_baud, rate_seconds, info.latency_ms))
    return checks


def check_loop_rate(port: str, ids: Sequence[int], baud: int, seconds: float = 1.0,
                    latency_ms: int | None = None) -> Check:
    """Sync read + zero-current sync write for ``seconds``, as the haptic tick does."""
    try:
        with _open_bus(port, ids, baud) as bus:
            bus.configure()
            zeros = np.zeros(len(ids))
            for _ in range(20):  # warm-up
                bus.read_state()
                bus.write_currents(zeros)
            failures = bus.stats.read_failures
            dts = []
            t = time.perf_counter()
            t_end = t + seconds
            while t < t_end:
                bus.read_state()
                bus.write_currents(zeros)
                now = time.perf_counter()
                dts.append(now - t)
                t = now
            failures = bus.stats.read_failures - failures
    except BusError as exc:
        return Check("leader loop rate", "fail", f"the read+write loop stopped: {exc}",
                     f"fix the motor checks above, then run `{doctor_command(leader=port)}` "
                     "again")
    loop = np.asarray(dts)
    hz = float(1.0 / np.median(loop))
    data = {"loop_hz_median": hz, "loop_us_p99": float(np.percentile(loop, 99) * 1e6),
            "iterations": int(loop.size), "read_failures": int(failures), "baud": baud}
    detail = (f"{hz:.0f} Hz median (p99 {data['loop_us_p99']:.0f} µs) over {loop.size} "
              f"ticks at {baud} baud, {failures} failed reads")
    if hz < MIN_LOOP_HZ:
        if latency_ms is not None and latency_ms > 1:
            fix = "set the USB latency timer to 1 ms (see 'leader latency timer')"
        elif baud < 1_000_000:
            fix = "raise the motors' baud rate to 4 Mbps (see 'leader motors')"
        else:
            fix = "close other programs on this port and reduce CPU load (no VM USB passthrough)"
        return Check("leader loop rate", "warn", f"{detail}; below {MIN_LOOP_HZ:.0f} Hz", fix,
                     data)
    if failures > MAX_FAILED_READS * loop.size:
        return Check("leader loop rate", "warn", f"{detail} (over {MAX_FAILED_READS:.0%})",
                     "failed reads mean a noisy or loose bus: check the cables and the supply",
                     data)
    return Check("leader loop rate", "ok", detail, data=data)


# ----------------------------------------------------------------------------------- IMU
def check_imu(port: str, kind: str | None, seconds: float = 0.5) -> Check:
    """Whether valid orientation frames arrive, and how fast."""
    try:
        imu = importlib.import_module("acef.devices.imu")
    except ImportError:
        return Check("imu", "warn", "imu support not installed",
                     "install an acef version that includes acef.devices.imu")
    kinds = sorted(imu.READERS)
    with_kind = (f"name the kind, e.g. `{doctor_command(imu=port, imu_kind=kinds[0])}` "
                 f"(kinds: {', '.join(kinds)})")
    if kind is None:
        return Check("imu", "fail", f"no IMU kind given for {port}", with_kind)
    if kind not in imu.READERS:
        return Check("imu", "fail", f"unknown IMU kind {kind!r}", with_kind)
    if not os.path.exists(port):
        return Check("imu", "fail", f"{port} does not exist",
                     f"run `{doctor_command(imu='PORT', imu_kind=kind)}` with one of the present "
                     f"ports ({_port_listing()})")
    try:
        with imu.open_imu(kind, port) as reader:
            first = reader.wait_for_sample(1.0)
            time.sleep(seconds)
            last = reader.latest()
    except imu.ImuError as exc:
        return Check("imu", "fail", str(exc),
                     f"check the wiring, power and baud rate, and that the sensor is a {kind}")
    if last is None or last.seq == first.seq:
        return Check("imu", "warn", f"{kind} on {port}: one frame, then none for {seconds} s",
                     "check the sensor's output rate setting and the cable")
    rate = (last.seq - first.seq) / (last.t - first.t)
    return Check("imu", "ok", f"{kind} on {port}: frames arrive at {rate:.0f} Hz",
                 data={"rate_hz": rate})


# ---------------------------------------------------------------------------- robot arm
MIN_XARM_FIRMWARE = (1, 8, 0)  # servo mode with the real-time report as acef uses them


def _reachable(ip: str, port: int, timeout_s: float = 1.0) -> str:
    """'' when a TCP connection to ip:port opens, else why not."""
    try:
        with socket.create_connection((ip, port), timeout=timeout_s):
            return ""
    except OSError as exc:
        return str(exc) or type(exc).__name__


def check_xarm(ip: str, port: int | None = None) -> list[Check]:
    """An xArm controller at `ip`: reachable (commands and the 30003 report), its firmware and
    arm, its mode and state, and its errors and warnings, each with the fix; and where acef's
    adapter takes the contact force from. Read-only: the arm is not enabled and does not
    move."""
    from acef.followers import xarm

    command_port = xarm.CONTROL_PORT if port is None else port
    where = f"{ip}:{command_port}"
    checks = []
    for name, p in (("robot commands", command_port), ("robot report", xarm.REPORT_PORT)):
        why = _reachable(ip, p)
        if why:
            checks.append(Check(name, "fail", f"{ip}:{p} does not answer ({why})",
                                f"check that the controller box is on, the Ethernet cable, and "
                                f"that this PC is on the robot's subnet (`ping {ip}`); the "
                                "robot's IP is on the controller box's label"))
            return checks
        checks.append(Check(name, "ok", f"{ip}:{p} answers"))
    try:
        api = xarm.open_api(ip, port)
    except DeviceError as exc:
        checks.append(Check("robot controller", "fail", str(exc), "power-cycle the controller"))
        return checks
    try:
        version = api.version_number
        detail = f"xArm {api.axis} joints, firmware v{'.'.join(map(str, version))} at {where}"
        data = {"axis": api.axis, "firmware": list(version)}
        if tuple(version) < MIN_XARM_FIRMWARE:
            checks.append(Check("robot firmware", "warn", detail,
                                "update the firmware with UFactory Studio (Settings → "
                                "Firmware Update) to 1.8 or newer", data))
        else:
            checks.append(Check("robot firmware", "ok", detail, data=data))
        checks.append(_xarm_mode_state(api))
        checks.extend(_xarm_errors(api))
        checks.append(Check("robot contact source", "ok", xarm.CONTACT_SOURCE,
                            data={"contact_source": xarm.CONTACT_SOURCE}))
    finally:
        api.disconnect()
    return checks


def _xarm_mode_state(api: Any) -> Check:
    from acef.followers import xarm

    code, state = api.get_state()
    time.sleep(0.2)  # the mode comes with the real-time report (≈ 100 Hz)
    mode = api.mode
    detail = (f"mode {mode} ({xarm.MODES.get(mode, '?')}), state {state} "
              f"({xarm.STATES.get(state, '?')})")
    data = {"mode": mode, "state": state}
    if code != 0:
        return Check("robot mode", "fail", f"get_state failed (SDK code {code})",
                     "power-cycle the controller", data)
    if state in (4, 5):
        return Check("robot mode", "ok", f"{detail}: not enabled; `acef teleop --backend xarm` "
                     "enables it and enters servo mode", data=data)
    return Check("robot mode", "ok", detail, data=data)


def _xarm_errors(api: Any) -> list[Check]:
    from acef.followers import xarm

    code, (error, warning) = api.get_err_warn_code()
    if code != 0:
        return [Check("robot errors", "fail", f"get_err_warn_code failed (SDK code {code})",
                      "power-cycle the controller")]
    checks = []
    if error:
        checks.append(Check("robot errors", "fail", xarm.error_words(error),
                            f"{xarm.FIXES.get(error, xarm.DEFAULT_FIX)}; `acef teleop "
                            "--backend xarm` clears an error that no longer applies",
                            {"error_code": error}))
    else:
        checks.append(Check("robot errors", "ok", "no controller error", data={"error_code": 0}))
    if warning:
        checks.append(Check("robot warnings", "warn", xarm.warn_words(warning),
                            "clear it in UFactory Studio (it clears at start-up too)",
                            {"warn_code": warning}))
    return checks


# ----------------------------------------------------------------------------- reporting
def format_report(checks: Sequence[Check]) -> str:
    """Plain text, one line per check, its fix indented below."""
    lines = []
    for c in checks:
        lines.append(f"[{c.status:^4}] {c.name}: {c.detail}")
        if c.fix:
            lines.append(f"       fix: {c.fix}")
    fails = sum(c.status == "fail" for c in checks)
    warns = sum(c.status == "warn" for c in checks)
    lines.append(f"{len(checks)} checks: {fails} failed, {warns} warnings")
    return "\n".join(lines)


def report_json(checks: Sequence[Check]) -> str:
    return json.dumps([asdict(c) for c in checks], indent=2, default=str)


def exit_code(checks: Sequence[Check]) -> int:
    """1 when any check failed (warnings do not fail the doctor)."""
    return int(any(c.status == "fail" for c in checks))


def check_ur(ip: str) -> list[Check]:
    """A UR e-Series controller at `ip`: its RTDE stream (TCP 30004, through ur_rtde's receive
    interface), its robot mode and safety mode, each with the fix; and the contact source
    acef's adapter uses with its reading now. Read-only: nothing is uploaded, the arm does
    not move."""
    from acef.followers import ur

    why = _reachable(ip, ur.RTDE_PORT)
    if why:
        return [Check("robot rtde", "fail", f"{ip}:{ur.RTDE_PORT} does not answer ({why})",
                      f"check the robot's IP (teach pendant: Settings → System → Network), the "
                      f"cable, and `ping {ip}`")]
    import rtde_receive

    try:
        receive = rtde_receive.RTDEReceiveInterface(ip, ur.FREQUENCY, ur.DOCTOR_VARIABLES)
    except RuntimeError as exc:
        return [Check("robot rtde", "fail", f"RTDE at {ip} refused the stream ({exc})",
                      "reboot the controller; check that no other program holds RTDE")]
    try:
        deadline = time.monotonic() + 2.0
        while receive.getTimestamp() <= 0.0 and time.monotonic() < deadline:
            time.sleep(0.01)
        mode, safety = int(receive.getRobotMode()), int(receive.getSafetyMode())
        force = [round(f, 1) for f in receive.getActualTCPForce()[:3]]
    finally:
        receive.disconnect()
    checks = [Check("robot rtde", "ok", f"{ip}:{ur.RTDE_PORT} streams RTDE")]
    if mode == ur.RUNNING:
        checks.append(Check("robot mode", "ok", "running (powered on, brakes released)",
                            data={"robot_mode": mode}))
    else:
        checks.append(Check("robot mode", "fail", f"robot mode {mode}: not running",
                            "power the robot on and release the brakes on the teach pendant",
                            {"robot_mode": mode}))
    words = ur.SAFETY_MODES.get(safety, f"safety mode {safety}")
    if safety in (1, 2):
        checks.append(Check("robot safety", "ok", words, data={"safety_mode": safety}))
    else:
        checks.append(Check("robot safety", "fail", words, ur.SAFETY_FIXES.get(
            safety, "see the teach pendant, fix it, then start again"),
            {"safety_mode": safety}))
    checks.append(Check("robot contact source", "ok", f"{ur.CONTACT_SOURCE}; reads {force} N now",
                        data={"contact_source": ur.CONTACT_SOURCE, "tcp_force_N": force}))
    return checks
