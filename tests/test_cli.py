"""The `acef` command line, run as a user runs it."""

from __future__ import annotations

import argparse
import inspect
import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from acef.assembly.session import HARDWARE_RATE_HZ
from acef.cli.main import build_parser, run_verb
from acef.errors import InputError, NonFiniteError
from acef.feedback import FeedbackConfig
from acef.record import DatasetReader
from acef.robots import builtin_robots


def acef(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "acef.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_robots_json_lists_every_robot_with_its_fields():
    result = acef("robots", "--json")
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert [r["name"] for r in rows] == builtin_robots()
    for row in rows:
        assert {"name", "dof", "model_source", "ee_frame"} <= set(row)
        assert row["dof"] in (6, 7)


def test_bench_ik_json_reports_both_solvers():
    result = acef("bench", "ik", "--robot", "panda", "--seconds", "1", "--json")
    assert result.returncode == 0, result.stderr
    (row,) = json.loads(result.stdout)
    for key in ("robot", "median_us", "p99_us", "baseline_median_us", "max_pos_err_mm",
                "max_rot_err_deg"):
        assert key in row
    assert row["robot"] == "panda" and row["median_us"] > 0 and row["baseline_median_us"] > 0
    assert row["max_pos_err_mm"] < 5.0


def test_unknown_robot_is_one_clear_error():
    result = acef("bench", "ik", "--robot", "franka")
    assert result.returncode == 2
    assert "unknown robot 'franka'" in result.stderr and "panda" in result.stderr
    assert "Traceback" not in result.stderr


def test_demo_writes_summary_and_plot(tmp_path):
    result = acef("demo", "--seconds", "5", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("cue", "targets", "contact_feedback_mean_N", "tracking_error_mm_p95",
                "tick_us_median", "tick_us_p99", "realtime_factor", "robot", "velocity_term",
                "feedback", "params", "passivity", "reflex", "contact_source"):
        assert key in summary
    for key in ("signed_correlation", "contact_axes", "direction", "timing", "fidelity",
                "free_motion", "lag", "weight", "params"):
        assert key in summary["cue"]
    assert summary["robot"] == "panda" and summary["params"]["mode"] == "observer"
    assert summary["params"]["deadband"] == FeedbackConfig().deadband  # parameters echoed
    assert "perturbed model" in summary["contact_source"]
    # where the estimate passed the contact limit, the summary says a real arm would stop
    assert summary["reflex"] is None or "would have stopped" in summary["reflex"]
    assert summary["contact_feedback_mean_N"] > 0.1
    assert (tmp_path / "demo.png").stat().st_size > 10_000
    assert "cue observer (contact estimate: momentum observer" in result.stdout
    assert "cue direction" in result.stdout and "onset median" in result.stdout


def test_bench_feedback_json_compares_the_cue_modes_and_what_they_must_beat():
    from acef.experiments.cue_study import VARIANTS

    result = acef("bench", "feedback", "--seconds", "5", "--json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert list(out["variants"]) == list(VARIANTS)
    modes = [v["setup"]["feedback"]["mode"] for v in out["variants"].values()]
    assert modes == ["observer", "observer", "paper"]
    exact = out["variants"]["observer, exact model (upper bound)"]["setup"]["model_error"]
    assert exact["mass_scale"] == 1.0 and exact["friction_share"] == 0.0
    for scenario in ("demo", "press_hold_release"):
        labels = [row["label"] for row in out["rows"][scenario]]
        assert labels[:3] == list(VARIANTS)
        assert "on/off (made from the default's run)" in labels
        assert any(label.startswith("mirrored z") for label in labels)
        for row in out["rows"][scenario][:3]:
            assert set(row["values"]) >= {"in_contact_r", "onset_median_s", "weight_span_N"}
    default = out["variants"][next(iter(VARIANTS))]
    assert default["payloads"]["masses_kg"] == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    ceiling = default["press_hold_release"]["estimator_ceiling"]
    assert set(ceiling) == {"delta_ee", "joint_statics", "observer"}
    assert ceiling["observer"]["in_contact_r"] > ceiling["delta_ee"]["in_contact_r"]


def test_record_info_export_replay(tmp_path):
    data, lerobot = tmp_path / "data", tmp_path / "lerobot"
    result = acef("record", "--episodes", "1", "--out", str(data), "--max-seconds", "1.5",
                  "--image-size", "64")
    assert result.returncode == 0, result.stderr
    assert "recorded 1 episodes" in result.stdout
    info = acef("dataset", "info", str(data), "--json")
    assert info.returncode == 0, info.stderr
    assert json.loads(info.stdout)["episodes"] == 1
    exported = acef("export", "lerobot", str(data), "--to", str(lerobot))
    assert exported.returncode == 0, exported.stderr
    assert (lerobot / "meta" / "info.json").is_file()
    replayed = acef("replay", str(data), "--episode", "0")
    assert replayed.returncode == 0, replayed.stderr
    assert json.loads(replayed.stdout)["max_state_error_m"] <= 1e-9
    missing = acef("replay", str(data), "--episode", "7")
    assert missing.returncode == 2 and "no demo_7" in missing.stderr
    assert "Traceback" not in missing.stderr


def test_user_errors_are_one_line_and_bugs_keep_their_traceback(capsys):
    def bad_input(_):
        raise InputError("unknown robot 'franka'; registered robots: panda")

    assert run_verb(bad_input, argparse.Namespace()) == 2
    err = capsys.readouterr().err
    assert err == "acef: error: unknown robot 'franka'; registered robots: panda\n"

    def safety_stop(_):
        raise NonFiniteError("follower", "follower TCP", [float("nan")] * 3)

    assert run_verb(safety_stop, argparse.Namespace()) == 2
    assert "torque is off" in capsys.readouterr().err

    def bug(_):
        raise ValueError("an internal invariant broke")

    with pytest.raises(ValueError, match="internal invariant"):
        run_verb(bug, argparse.Namespace())


def test_joint_copy_leader_from_the_command_line():
    ran = acef("teleop", "--leader-type", "joint-copy", "--seconds", "0.5")
    assert ran.returncode == 0, ran.stderr
    assert "ticks in" in ran.stdout
    refused = acef("teleop", "--leader-type", "joint-copy", "--feedback", "on", "--seconds", "1")
    assert refused.returncode == 2 and "no motors to render force" in refused.stderr
    assert "Traceback" not in refused.stderr


def test_experiment_report_needs_saved_results(tmp_path):
    missing = acef("experiment", "report")
    assert missing.returncode == 2 and "--results DIR" in missing.stderr
    empty = acef("experiment", "report", "--results", str(tmp_path))
    assert empty.returncode == 2 and "no experiment results" in empty.stderr
    both = acef("experiment", "stacking", "--trials", "3", "--paper")
    assert both.returncode == 2 and "not allowed with" in both.stderr


def test_cli_defaults_are_the_librarys():
    """Each option that stands for a library parameter defaults to that parameter's default."""
    pytest.importorskip("torch")
    from acef.assembly.robot_server import run_robot_server
    from acef.assembly.session import run_teleop
    from acef.experiments import ablation, collection, dragging, mopping, stacking
    from acef.experiments.imitation import run_imitation_experiment
    from acef.learn import evaluate, train
    from acef.record.session import record_sim

    def defaults(fn):
        return {k: p.default for k, p in inspect.signature(fn).parameters.items()}

    def parsed(*argv):
        return vars(build_parser().parse_args(list(argv)))

    pairs = [
        (parsed("experiment", "imitation"), defaults(run_imitation_experiment),
         {"demos": "n_demos", "steps": "steps", "episodes": "episodes", "seed": "seed",
          "out": "out_dir", "config": "config", "senses": "senses", "paper": "paper"}),
        (parsed("train", "d"), defaults(train),
         {"steps": "steps", "out": "out_ckpt", "log_every": "log_every", "device": "device",
          "force": "force", "cameras": "cameras", "privileged": "privileged"}),
        (parsed("eval", __file__), defaults(evaluate),
         {"task": "task", "episodes": "episodes", "robot": "robot", "seed": "seed",
          "videos": "videos"}),
        (parsed("record", "--out", "d"), defaults(record_sim),
         {"record_rate": "rate_hz", "velocity_term": "velocity_term",
          "operator": "operator", "successes": "successes", "max_seconds": "max_seconds"}),
        (parsed("teleop"), defaults(run_teleop), {"imu": "imu_port",
                                                  "view": "view", "view_host": "view_host",
                                                  "view_port": "view_port",
                                                  "follower": "follower"}),
        (parsed("robot-server"), defaults(run_robot_server), {"backend": "backend",
                                                               "bind": "bind"}),
        (parsed("experiment", "ablation"), defaults(ablation.run_ablation),
         {"trials": "trials", "seed": "seed"}),
        *[(parsed("experiment", m.__name__.rsplit(".", 1)[1]),
           defaults(getattr(m, f"run_{m.__name__.rsplit('.', 1)[1]}")),
           {"trials": "trials", "seed": "seed", "jobs": "jobs"})
          for m in (stacking, dragging, mopping, collection)],
    ]
    for cli, library, names in pairs:
        for option, parameter in names.items():
            assert cli[option] == library[parameter], (option, cli[option], library[parameter])
    # None: chosen when the command runs (teleop's rate: the library's with hardware; record's
    # seed: 0, or with --resume one past the dataset's last)
    assert parsed("teleop")["rate"] is None and parsed("record", "--out", "d")["seed"] is None
    assert defaults(run_teleop)["rate_hz"] == HARDWARE_RATE_HZ and defaults(record_sim)["seed"] == 0


def test_ctrl_c_during_record_keeps_the_episodes_and_says_how_many(tmp_path):
    """Ctrl-C goes to the whole process group (the render process too): the recording stops
    with exit 130 and one line, no child's traceback, and what it says was saved is there."""
    out = tmp_path / "data"
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    run = subprocess.Popen([sys.executable, "-m", "acef.cli", "record", "--episodes", "30",
                            "--max-seconds", "1", "--image-size", "16", "--out", str(out)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                           start_new_session=True)
    first = out / "demos.episodes" / "demo_0.hdf5"
    deadline = time.monotonic() + 300
    while not first.exists() and run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    assert first.exists(), run.communicate(timeout=60)[1][-3000:]
    os.killpg(run.pid, signal.SIGINT)
    _, err = run.communicate(timeout=120)
    assert run.returncode == 130, err[-3000:]
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err[-3000:]
    saved = re.fullmatch(rf"acef record: stopped by Ctrl-C; (\d+) episodes saved in {out}",
                         err.strip().splitlines()[-1])
    assert saved is not None, err[-3000:]
    with DatasetReader(out) as reader:
        assert len(reader) == int(saved.group(1)) >= 1


def test_the_cli_renders_off_screen_on_a_machine_without_a_display():
    """The verb modules import mujoco, which picks its GL backend then: a CLI that set
    MUJOCO_GL only once it ran got GLFW, and `acef eval` failed without a display."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    code = ("import acef.cli, mujoco\n"
            "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/>"
            "</worldbody></mujoco>')\n"
            "print(mujoco.Renderer(m, 16, 16).render().shape)\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120, env=env)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "(16, 16, 3)"


def test_imitation_with_a_readme_but_nowhere_to_save_is_refused_before_it_runs():
    result = acef("experiment", "imitation", "--tasks", "lift", "--readme", "README.md")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "acef: error: --readme needs --results DIR (where the rows are saved, then put into "
        "the README): add e.g. --results docs/experiments"]
