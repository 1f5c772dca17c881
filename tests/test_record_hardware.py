"""Recording a teleoperation session on the (emulated) Dynamixel leader, under signal control."""

from __future__ import annotations

import os
import signal
import threading

import numpy as np
from conftest import eventually, torque_enables

from acef.devices.calibration import LeaderCalibration
from acef.emulators.dynamixel import DynamixelEmulator
from acef.emulators.leader_plant import LeaderPlant, holding_hand
from acef.leader.sim import SimulatedLeader
from acef.record import dataset_info, read_episode
from acef.record.session import record_hardware

START = np.array([0.0, 0.3, 0.4])


def test_signals_start_stop_and_discard_episodes_on_the_hardware_path(tmp_path):
    sim = SimulatedLeader(timestep=0.001)
    sim.reset(START)
    plant = LeaderPlant(sim, tip_force=holding_hand(START))  # a hand resting on the handle
    calibration = LeaderCalibration(
        ids=(1, 2, 3), offsets=(0.0, 0.0, 0.0), directions=(1, 1, 1),
        leader_spec=sim.arm.spec.name, model_numbers=(1020,) * 3, baud=4_000_000,
    )
    path = calibration.save(tmp_path / "leader.json")
    events: list[tuple[str, object]] = []
    seen = threading.Condition()
    done = threading.Event()
    pid = os.getpid()
    # a person at the keyboard: record, stop; record again, discard; record, stop; Ctrl-C.
    # Each key waits for the session to act on the one before (a pause, then the event it
    # causes): timers fired all at once could land after the session restored the default
    # handlers on a busy machine, and a SIGUSR1 then kills the test runner itself.
    script = [(0.3, signal.SIGUSR1, "begin"), (1.0, signal.SIGUSR1, "failure"),
              (0.3, signal.SIGUSR1, "begin"), (0.4, signal.SIGUSR2, "discard"),
              (0.3, signal.SIGUSR1, "begin"), (1.0, signal.SIGUSR1, "failure"),
              (0.5, signal.SIGINT, None)]

    def answered(count: int, answer: str) -> bool:
        return done.is_set() or (len(events) > count and events[-1][0] == answer)

    def person() -> None:
        for pause, sig, answer in script:
            with seen:
                count = len(events)
            if done.wait(pause):
                return
            os.kill(pid, sig)
            with seen:
                if answer and not seen.wait_for(lambda c=count, a=answer: answered(c, a), 60.0):
                    return

    keys = threading.Thread(target=person, daemon=True)

    def on_event(name: str, value: object) -> None:
        with seen:
            events.append((name, value))
            seen.notify_all()
        if name == "ready":
            keys.start()

    with DynamixelEmulator((1, 2, 3), plant) as emulator:
        port = emulator.port
        try:
            record_hardware(
                "panda", emulator.port, tmp_path / "data", calibration=str(path),
                image_size=(64, 64), loop_hz=500.0, on_event=on_event, max_ticks=20_000,
                view="none", task="lift", seed=5,
            )
        finally:  # a session that stopped early must not leave signals for the test runner
            done.set()
            with seen:
                seen.notify_all()
            keys.join(timeout=5.0)
        limp = eventually(lambda: torque_enables(emulator) == [0, 0, 0])
    names = [name for name, _ in events]
    assert names[:1] == ["ready"]
    assert names.count("begin") == 3 and names.count("discard") == 1
    assert names.count("failure") == 2  # stopped by the person, failed by the task (below)
    info = dataset_info(tmp_path / "data")
    assert info["episodes"] == 2
    episode = read_episode(tmp_path / "data", 0, keys=["robot/qpos", "camera/agentview"])
    frames = len(episode["frames"]["robot/qpos"])
    assert 5 <= frames <= 25  # ≈ 1 s at 20 Hz; the renderer may drop some, never stalls
    assert episode["attrs"]["leader"] == port
    assert episode["frames"]["camera/agentview"].shape[1:] == (64, 64, 3)
    assert limp
    # graded by the task: a hand resting on the handle lifts nothing, and says so
    poses = []
    for k in (0, 1):
        ep = read_episode(tmp_path / "data", k, keys=["privileged/object_pose", "time"])
        assert ep["attrs"]["task"] == "lift" and ep["attrs"]["success"] is False
        assert ep["attrs"]["failure"] == "operator stopped: never grasped an object"
        t = ep["frames"]["time"][:, 0]
        # from its start, not the session's: its frames' span, within two frames at 20 Hz
        assert t[-1] - t[0] <= ep["attrs"]["time_s"] <= t[-1] - t[0] + 0.1
        poses.append(ep["frames"]["privileged/object_pose"][0])
    assert np.linalg.norm(poses[0][:2] - poses[1][:2]) > 1e-3  # the cube redrawn between them
