"""The live view without a browser: the shared frame, the markers and panel, the dark scene,
which view is chosen, and the web view's socket bound to loopback only."""

from __future__ import annotations

import contextlib
import os
import socket
import time
import urllib.request

import mujoco
import numpy as np
import pytest

from acef.assembly.builder import ScriptedPlan, build_sim_teleop
from acef.assembly.demo import demo_plan
from acef.robots.registry import get_spec
from acef.robots.scene import build_scene
from acef.sim.tasks import make_task
from acef.view import choose_view
from acef.view.frame import SLICES, SharedFrame
from acef.view.live import LiveView
from acef.view.overlay import ARROW_M_PER_N, Status, as_seen, lit, marker_geoms, status_lines


def listening_addresses(pid: int) -> set[str]:
    """Local addresses of the TCP sockets process `pid` listens on, from the kernel's tables
    (only that process's sockets: another program may listen on the same port over IPv6)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        with contextlib.suppress(OSError):
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
            if link.startswith("socket:["):
                inodes.add(link[8:-1])
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for line in f.readlines()[1:]:
                fields = line.split()
                address, hex_port = fields[1].split(":")
                if fields[3] == "0A" and fields[9] in inodes:
                    raw = bytes.fromhex(address)
                    host = (".".join(str(b) for b in raw[::-1]) if len(raw) == 4
                            else "ipv6:" + address)
                    found.add(f"{host}:{int(hex_port, 16)}")
    return found


def _frame(target, force, text=""):
    shared = SharedFrame(4)
    shared.begin()
    shared.state[:] = [1, 2, 3, 4]
    shared.numbers[:] = 0
    shared.numbers[SLICES["target"]] = target
    shared.numbers[SLICES["force"]] = force
    shared.end(text)
    return shared


def test_shared_frame_is_read_whole_once_and_never_mid_write():
    writer = _frame([0.1, 0.2, 0.3], [0, 0, 0], "hello")
    reader = SharedFrame(4, name=writer.name)
    try:
        frame = reader.read()
        assert frame is not None and frame.text == "hello"
        np.testing.assert_array_equal(frame.state, [1, 2, 3, 4])
        np.testing.assert_array_equal(frame["target"], [0.1, 0.2, 0.3])
        assert reader.read(after=frame.seq) is None  # nothing new
        writer.begin()
        writer.state[:] = 9
        assert reader.read(tries=3) is None  # a write in progress is never read
        writer.end()
        later = reader.read(after=frame.seq)
        assert later is not None and later.state[0] == 9 and later.text == "hello"
    finally:
        reader.close()
        writer.close()


def test_markers_put_the_ghost_on_the_target_and_the_arrow_along_the_cue():
    shared = _frame([0.4, 0.1, 0.2], [0.0, 0.0, 2.0],
                    Status(mode="m", task="stack heaviest to lightest").encode())
    try:
        frame = shared.read()
        base, tcp = np.array([-0.5, 0.0, 0.9]), np.array([0.0, 0.1, 1.0])
        ghost, shaft, head = marker_geoms(frame, base, tcp)
        np.testing.assert_allclose(ghost.pos, base + [0.4, 0.1, 0.2])
        assert shaft.type == mujoco.mjtGeom.mjGEOM_CYLINDER
        assert head.type == mujoco.mjtGeom.mjGEOM_ARROW
        # from the TCP, ARROW_M_PER_N per newton, pointing up (each geom's z axis)
        tip = tcp + [0, 0, 2.0 * ARROW_M_PER_N]
        np.testing.assert_allclose(shaft.pos - shaft.size[2] * np.array([0, 0, 1]), tcp,
                                   atol=1e-6)  # a cylinder is placed at its middle
        np.testing.assert_allclose(head.pos + [0, 0, head.size[2]], tip, atol=1e-6)
        for geom in (shaft, head):
            np.testing.assert_allclose(geom.mat.reshape(3, 3)[:, 2], [0, 0, 1], atol=1e-6)
        lines = status_lines(frame, contact_n=3.5)
        assert "force cue 2.00 N" in lines[1] and "shown only: no haptics" in lines[1]
        assert "IN CONTACT" in lines[2] and "stack heaviest to lightest" in lines
    finally:
        shared.close()
    quiet = _frame([0.4, 0.1, 0.2], [0.0, 0.01, 0.0])
    try:
        assert len(marker_geoms(quiet.read(), base, tcp)) == 1  # no arrow for no cue
    finally:
        quiet.close()


def test_a_scene_with_its_lights_off_is_a_dark_scene_in_the_view():
    """The dragging task's blind condition switches the scene's lights and headlight off (for
    the drag's latter half); a model in that state is drawn dark."""
    scene = build_scene(get_spec("panda"))
    make_task("box_dragging", lights_on=False).build(scene, np.random.default_rng(0))
    model = scene.compile()
    assert lit(model) and as_seen(model) is model  # lit at the start, as in the paper
    model.light_active[:] = 0
    model.vis.headlight.active = 0
    dark = as_seen(model)
    assert not lit(model) and dark is not model
    assert dark.geom_rgba[:, :3].max() < 0.05 and (dark.geom_matid == -1).all()
    assert model.geom_rgba[:, :3].max() > 0.5  # the physics' model is untouched


def test_auto_view_is_for_a_person_and_native_needs_a_display(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert choose_view("auto", person=False) == "none"
    assert choose_view("auto", person=True) == "web"
    assert choose_view("native", person=True) == "web"
    assert "needs a display" in capsys.readouterr().err
    monkeypatch.setenv("DISPLAY", ":99")
    assert choose_view("auto", person=True) == "native"


def test_a_taken_port_is_one_clear_error():
    from acef.errors import InputError

    system = build_sim_teleop("panda", ScriptedPlan(demo_plan()))
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(InputError, match=f"could not serve on 127.0.0.1:{port}.*--view-port"):
            LiveView("web", system.loop, system.follower, port=port)


def test_the_web_view_listens_on_loopback_only_and_serves_the_page():
    system = build_sim_teleop("panda", ScriptedPlan(demo_plan()))
    view = LiveView("web", system.loop, system.follower)
    try:
        port = int(view.url.rsplit(":", 1)[1].strip("/"))
        assert view.url == f"http://127.0.0.1:{port}/"
        # the viewer may reopen its socket when the model arrives: wait until it listens
        deadline = time.monotonic() + 10.0
        while not listening_addresses(view.process.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert listening_addresses(view.process.pid) == {f"127.0.0.1:{port}"}
        with urllib.request.urlopen(view.url, timeout=30) as reply:
            assert reply.status == 200
            assert reply.headers["Cross-Origin-Opener-Policy"] == "same-origin"
        tick = system.loop.tick()
        assert view.publish(tick)
        reader = SharedFrame(view.frame.state_size, name=view.frame.name)
        try:
            frame = reader.read()
        finally:
            reader.close()
        np.testing.assert_array_equal(frame["target"], tick.ee_target)
        np.testing.assert_allclose(frame["force"], system.workspace.direction_to_robot(
            tick.feedback.force))
        assert frame["factor"][0] == tick.feedback.factor and frame["sim_time"][0] == tick.time
        assert frame["clutch"][0] == 1.0 and frame["haptics"][0] == 1.0
        assert Status.decode(frame.text).mode == ""
        assert view.alive
    finally:
        view.close()
    assert not view.alive


def test_cli_refuses_a_view_without_a_person_and_a_task_on_the_leader_path(tmp_path):
    import subprocess
    import sys

    def acef(*args):
        return subprocess.run([sys.executable, "-m", "acef.cli", *args], capture_output=True,
                              text=True, timeout=120)

    run = acef("record", "--out", str(tmp_path / "d"), "--view", "web")
    assert run.returncode == 2 and "--view shows a person's session" in run.stderr
    assert not (tmp_path / "d").exists()
    run = acef("teleop", "--task", "lift")
    assert run.returncode == 2 and "--task needs --input keyboard|spacemouse" in run.stderr
