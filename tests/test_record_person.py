"""Recording with a person at the keyboard, typed into a terminal: start, save a success,
discard one and record again, save a failure, quit; the dataset holds what was saved only."""

from __future__ import annotations

import numpy as np

from acef.record import DatasetReader, dataset_file
from acef.record.hdf5 import episodes_dir
from acef.view.browser import TerminalSession


def test_keyboard_episode_controls_save_success_failure_and_discard_without_a_trace(tmp_path):
    out = tmp_path / "data"
    session = TerminalSession(["record", "--input", "keyboard", "--view", "none", "--out",
                               str(out), "--image-size", "32", "--record-rate", "50"])
    try:
        session.wait_for(r"\(home\)")
        session.send("\r")
        session.wait_for("episode 0: recording")
        session.send("ww", pause_s=0.3)
        session.send("y")
        session.wait_for("episode 0: saved as a success")
        session.send("\r")
        session.wait_for("episode 1: recording")
        session.send("rrrr", pause_s=0.3)  # only the discarded episode goes up
        session.send("x")
        session.wait_for("episode 1: discarded")
        session.send("\r")
        session.wait_for("episode 2: recording")
        session.send("ddd", pause_s=0.3)
        session.send("n")
        session.wait_for("episode 2: saved as a failure")
    finally:
        code = session.close(timeout_s=60)
    assert code == 0, session.output
    assert "committed 2 episodes" in session.output, session.output
    with DatasetReader(out) as reader:
        assert reader.numbers == [0, 1]
        episodes = [reader.read_episode(k, keys=["ee/target_pos"]) for k in reader.numbers]
    assert [e["attrs"]["success"] for e in episodes] == [True, False]
    assert [e["attrs"]["input"] for e in episodes] == ["keyboard", "keyboard"]
    first, second = (e["frames"]["ee/target_pos"] for e in episodes)
    home = first[0]
    np.testing.assert_allclose(first[-1] - home, [0.01, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(second[0], home, atol=1e-9)  # each start puts the scene back
    np.testing.assert_allclose(second[-1] - home, [0.0, -0.015, 0.0], atol=1e-9)
    # the discarded episode's 2 cm climb is nowhere, and no file of it was left
    assert max(first[:, 2].max(), second[:, 2].max()) <= home[2] + 1e-9
    files = sorted(p.name for p in episodes_dir(dataset_file(out)).glob("*.hdf5"))
    assert files == ["demo_0.hdf5", "demo_1.hdf5"]
