"""acef.learn on what `acef record` wrote: the user's path, record → train → eval, at tiny
sizes, and the messages for bad input. Needs the optional `learn` extra (torch).

The dataset is the session fixture `lift_recording` (conftest.py): two Lift episodes by the
task-solving operator with 32×32 cameras. Whether a policy learns the task is measured by
`acef bench learn`, not here (it takes an hour on two cores).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from conftest import acef_cli  # noqa: E402

from acef.errors import InputError  # noqa: E402
from acef.experiments.imitation import run_imitation_experiment  # noqa: E402
from acef.experiments.imitation_results import save_results  # noqa: E402
from acef.experiments.report import update_readme  # noqa: E402
from acef.learn.act import ACT, TemporalEnsembler, act_loss, tiny_config  # noqa: E402
from acef.learn.data import DemoDataset, resize_images  # noqa: E402
from acef.learn.evaluate import (  # noqa: E402
    PARTIAL,
    ConstantPolicy,
    evaluate,
    rollout,
    summarise,
)
from acef.learn.train import load_checkpoint, load_policy, log_path, train  # noqa: E402
from acef.record import DatasetReader, DatasetWriter  # noqa: E402


@pytest.fixture(scope="module")
def trained(lift_recording, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The tiny ACT with its default inputs, 120 steps on the recording."""
    path, _ = lift_recording
    ckpt = tmp_path_factory.mktemp("ckpt") / "policy.pt"
    return train(path, "tiny", 120, ckpt, log_every=20, threads=1, progress=False)


def test_record_train_eval_is_one_path(lift_recording, tmp_path):
    """`acef train` on exactly what `acef record` wrote, then `acef eval` from the checkpoint
    alone: the task, the robot and the inputs travel with it."""
    path, _ = lift_recording
    ckpt = tmp_path / "p.pt"
    trained = acef_cli("train", str(path), "--policy", "act", "--config", "tiny", "--steps",
                       "20", "--log-every", "10", "--out", str(ckpt))
    assert trained.returncode == 0, trained.stderr[-3000:]
    fit = json.loads(trained.stdout)
    assert (fit["task"], fit["robot"], fit["episodes"]) == ("lift", "panda", 2)
    # the paper's inputs, plus the force channels: the recording had feedback on
    assert fit["inputs"] == {"state": ["robot/qpos", "robot/gripper", "force/tracking_error",
                                       "force/tracking_factor"],
                             "cameras": ["camera/agentview", "camera/wrist"]}
    assert Path(fit["loss_plot"]).stat().st_size > 5000 and "step 20/20" in trained.stderr
    evaluated = acef_cli("eval", str(ckpt), "--episodes", "1", "--horizon", "1")
    assert evaluated.returncode == 0, evaluated.stderr[-3000:]
    out = evaluated.stdout
    assert "lift on panda: " in out and "rollouts succeeded" in out and "Wilson 95 %" in out
    videos = sorted((tmp_path / "p_videos").glob("*.mp4"))
    assert len(videos) == 1 and f"video {videos[0]}" in out
    refused = acef_cli("eval", str(ckpt), "--task", "stack", "--episodes", "1")
    assert refused.returncode == 2
    assert "trained on task 'lift' with robot 'panda'" in refused.stderr
    assert "Traceback" not in refused.stderr


def test_training_learns_the_recorded_actions(trained, lift_recording):
    """Against the data's mean action (what an untrained network outputs), the trained policy
    predicts the demonstrations' next actions far better, from their own observations."""
    path, _ = lift_recording
    log = [json.loads(line) for line in log_path(trained["ckpt"]).read_text().splitlines()]
    assert [r["step"] for r in log] == [20, 40, 60, 80, 100, 120]
    assert log[-1]["loss"] < 0.5 * log[0]["loss"]
    policy = load_policy(trained["ckpt"])
    mean = ConstantPolicy(policy).act({})
    keys = [*policy.state_slices, *policy.camera_keys]
    errors, baseline = [], []
    with DatasetReader(path) as reader:
        for k in reader:
            frames = reader.read_episode(k)["frames"]
            actions = np.concatenate([frames["action/q_target"], frames["action/gripper"]], 1)
            for t in range(0, len(actions), 5):
                chunk = policy.predict_chunk({key: frames[key][t] for key in keys})
                errors.append(np.abs(chunk[0] - actions[t]).mean())
                baseline.append(np.abs(mean - actions[t]).mean())
    assert np.mean(errors) < 0.5 * np.mean(baseline), (np.mean(errors), np.mean(baseline))


class ReplayedDemonstration:
    """A controller that plays back a recorded episode's actions at the recording rate."""

    camera_keys: tuple[str, ...] = ()
    render_size = None
    rate_hz = 20.0
    velocity_term = "v2"

    def __init__(self, actions: np.ndarray, joints: int):
        self.actions, self.joints, self.t = actions, joints, 0

    def reset(self) -> None:
        self.t = 0

    def act(self, obs: dict) -> np.ndarray:
        action = self.actions[min(self.t, len(self.actions) - 1)]
        self.t += 1
        return action

    def split(self, action: np.ndarray) -> dict[str, np.ndarray]:
        return {"action/q_target": action[:self.joints], "action/gripper": action[self.joints:]}


def test_a_demonstrations_actions_replayed_in_a_rollout_do_the_task(lift_recording):
    """Rollout seed s is the instance recording seed s drew, and a recorded action means in a
    rollout what it meant when recorded: played back open-loop at 20 Hz, each demonstration
    lifts its cube again, and its observations come back as recorded."""
    path, _ = lift_recording
    with DatasetReader(path) as reader:
        for k in reader:
            ep = reader.read_episode(k, ["action/q_target", "action/gripper",
                                         "privileged/object_pose"])
            actions = np.concatenate([ep["frames"]["action/q_target"],
                                      ep["frames"]["action/gripper"]], 1)
            demo = ReplayedDemonstration(actions, 7)
            result = rollout(demo, "lift", ep["attrs"]["seed"], "panda",
                             horizon_s=len(actions) / 20.0)
            assert result["success"], (k, result)
    # a held cube at another seed is another instance: the same actions do not lift it
    other = rollout(ReplayedDemonstration(actions, 7), "lift", 12345, "panda",
                    horizon_s=len(actions) / 20.0)
    assert not other["success"]


def test_checkpoint_reloads_to_identical_actions(trained, lift_recording):
    path, _ = lift_recording
    a, b = load_policy(trained["ckpt"]), load_policy(trained["ckpt"])
    with DatasetReader(path) as reader:
        frames = reader.read_episode(0)["frames"]
    for t in (0, 10, 30):
        obs = {k: frames[k][t] for k in [*a.state_slices, *a.camera_keys]}
        np.testing.assert_array_equal(a.predict_chunk(obs), b.predict_chunk(obs))
        np.testing.assert_array_equal(a.act(obs), b.act(obs))
    payload = load_checkpoint(trained["ckpt"])
    assert payload["step"] == 120 and payload["optimizer"]["state"]
    assert (payload["task"], payload["robot"]) == ("lift", "panda")


def test_resume_continues_exactly(lift_recording, tmp_path):
    path, _ = lift_recording
    straight = train(path, "tiny", 12, tmp_path / "a.pt", log_every=4, threads=1,
                     progress=False)
    train(path, "tiny", 8, tmp_path / "b.pt", log_every=4, threads=1, progress=False)
    resumed = train(path, None, 12, tmp_path / "b.pt", resume=True, log_every=4, threads=1,
                    progress=False)
    assert resumed["start_step"] == 8 and resumed["steps"] == 12
    a, b = load_checkpoint(tmp_path / "a.pt"), load_checkpoint(tmp_path / "b.pt")
    for key, value in a["model"].items():
        torch.testing.assert_close(b["model"][key], value, rtol=0, atol=0)
    assert {int(s["step"]) for s in b["optimizer"]["state"].values()} == {12}
    assert straight["final"]["loss"] == resumed["final"]["loss"]
    assert [json.loads(line)["step"] for line in
            log_path(tmp_path / "b.pt").read_text().splitlines()] == [4, 8, 12]
    with pytest.raises(InputError, match="different from the checkpoint"):
        train(path, tiny_config(chunk=5), 30, tmp_path / "b.pt", resume=True)


def _without(src: Path, dst: Path, key: str) -> None:
    """A copy of the dataset at `src` lacking frame key `key` (as an older recording would)."""
    with DatasetReader(src) as reader:
        features = {k: f for k, f in reader.features.items() if k != key}
        xml = reader.episode_attrs(reader.numbers[0])["model_file"]
        with DatasetWriter(dst, reader.env_args, xml, features) as writer:
            for k in reader:
                ep = reader.read_episode(k, list(features))
                attrs = {a: v for a, v in ep["attrs"].items()
                         if a not in ("num_samples", "model_file", "success", "state_spec")}
                writer.begin_episode(attrs, model_xml=xml)
                for t in range(reader.episode_length(k)):
                    writer.add_frame({name: ep["frames"][name][t] for name in features})
                writer.end_episode(bool(ep["attrs"]["success"]))


def test_a_missing_key_names_itself_and_the_way_round(lift_recording, tmp_path):
    path, _ = lift_recording
    _without(path, tmp_path / "old", "force/tracking_error")
    with pytest.raises(InputError, match=r"no 'force/tracking_error'.*\(--no-force\)"):
        train(tmp_path / "old", "tiny", 1, tmp_path / "p.pt", progress=False)
    run = acef_cli("train", str(tmp_path / "old"), "--config", "tiny", "--steps", "1",
                   "--out", str(tmp_path / "p.pt"))
    assert run.returncode == 2 and run.stderr.count("\n") == 1
    assert "'force/tracking_error'" in run.stderr and "--no-force" in run.stderr
    fit = train(tmp_path / "old", "tiny", 1, tmp_path / "p.pt", force=False, progress=False)
    assert "force/tracking_error" not in fit["inputs"]["state"]
    _without(path, tmp_path / "blind", "camera/wrist")
    with pytest.raises(InputError, match=r"no 'camera/wrist'.*\(--no-cameras\)"):
        train(tmp_path / "blind", "tiny", 1, tmp_path / "q.pt", progress=False)


def test_a_checkpoint_is_refused_on_another_task_or_robot(trained):
    for given in ({"task": "stack"}, {"robot": "xarm7"}):
        with pytest.raises(InputError, match="trained on task 'lift' with robot 'panda'"):
            evaluate(trained["ckpt"], 1, progress=False, **given)


def test_partial_success_is_a_rate_over_the_failed_episodes():
    """The paper's Stack partial success, 44.4 % = 4 of 9 failed rollouts."""
    results = ([{"success": True, "failure": None}] * 10
               + [{"success": False, "failure": PARTIAL}] * 4
               + [{"success": False, "failure": "never grasped an object"}] * 5)
    out = summarise(results)
    assert (out["successes"], out["episodes"]) == (10, 19)
    assert out["partial_successes"] == 4 and out["partial_rate"] == pytest.approx(4 / 9)
    assert out["partial"]["n"] == 9
    assert out["failures"] == {"never grasped an object": 5, PARTIAL: 4}
    assert summarise([{"success": True, "failure": None}])["partial_rate"] is None


def test_images_are_resized_the_same_way_for_training_and_rollouts(lift_recording):
    path, _ = lift_recording
    cfg = tiny_config(image_size=(16, 16))
    ds = DemoDataset(path, cfg.state_keys, cfg.action_keys, cfg.chunk, cfg.camera_keys,
                     image_size=cfg.image_size)
    with DatasetReader(path) as reader:
        raw = reader.read_episode(0, ["camera/wrist"])["frames"]["camera/wrist"]
    assert ds.images[0].shape[1:] == (2, 16, 16, 3)
    np.testing.assert_array_equal(ds.images[0][:, 1], resize_images(raw, (16, 16)))
    # area averaging: each output pixel is the mean of its 2×2 block
    block = raw[3, :2, :2].astype(float).mean(axis=(0, 1))
    np.testing.assert_allclose(ds.images[0][3, 1, 0, 0], block, atol=0.5)


def test_dataset_chunks_pad_past_the_episode_end(lift_recording):
    path, _ = lift_recording
    cfg = tiny_config()
    ds = DemoDataset(path, cfg.state_keys, cfg.action_keys, chunk=10)
    length = len(ds.actions[0])
    last = ds[length - 3]
    assert last["is_pad"].tolist() == [False] * 3 + [True] * 7
    torch.testing.assert_close(last["actions"][3:], last["actions"][2].expand(7, -1))
    np.testing.assert_allclose(ds.stats.norm_state(np.concatenate(ds.states)).mean(0), 0,
                               atol=1e-9)


def test_temporal_ensembling_weights_oldest_prediction_most() -> None:
    ens = TemporalEnsembler(chunk=3, m=0.5)
    first = ens.update(np.array([[0.0], [1.0], [2.0]]))
    second = ens.update(np.array([[10.0], [11.0], [12.0]]))
    third = ens.update(np.array([[20.0], [21.0], [22.0]]))
    w = np.exp(-0.5 * np.arange(3))
    assert first[0] == 0.0
    assert second[0] == pytest.approx((w[0] * 1.0 + w[1] * 10.0) / w[:2].sum())
    assert third[0] == pytest.approx((w[0] * 2.0 + w[1] * 11.0 + w[2] * 20.0) / w.sum())
    fourth = ens.update(np.array([[30.0], [31.0], [32.0]]))  # the first chunk has expired
    assert fourth[0] == pytest.approx((w[0] * 12.0 + w[1] * 21.0 + w[2] * 30.0) / w.sum())
    ens.reset()
    assert ens.update(np.array([[5.0], [6.0], [7.0]]))[0] == 5.0


def test_act_with_images_and_padding_mask() -> None:
    cfg = tiny_config(chunk=4)
    torch.manual_seed(0)
    model = ACT(cfg, state_dim=5, action_dim=3, image_size=(32, 32))
    state, images = torch.randn(2, 5), torch.rand(2, 2, 3, 32, 32) * 255
    actions = torch.randn(2, 4, 3)
    is_pad = torch.tensor([[False, True, True, True]] * 2)
    pred, mu, logvar = model(state, images, actions, is_pad)
    assert pred.shape == (2, 4, 3) and mu is not None and mu.shape == (2, cfg.latent_dim)
    assert logvar is not None
    _, parts = act_loss(pred, actions, is_pad, mu, logvar, 0.0)
    first_only = (pred[:, :1] - actions[:, :1]).abs().mean().item()
    assert parts["l1"] == pytest.approx(first_only, rel=1e-5)
    model.eval()
    out, mu, _ = model(state, images)
    assert out.shape == (2, 4, 3) and mu is None
    with pytest.raises(ValueError, match="needs camera images"):
        model(state)


def test_imitation_experiment_end_to_end(tmp_path):
    """Both conditions collected through the leader with the same operator senses, trained on
    the paper's inputs and evaluated on the same seeds; ours beside the paper's figures."""
    out = run_imitation_experiment(n_demos=1, steps=3, episodes=1, out_dir=tmp_path,
                                   tasks=("lift",), config="tiny", progress=False,
                                   horizon_s=0.5)
    rows = {r["arm"]: r for r in out["rows"]}
    assert set(rows) == {"ff", "regular"}
    for arm, feedback in (("ff", True), ("regular", False)):
        row = rows[arm]
        assert row["feedback"] is feedback and row["robot"] == "panda"
        assert row["demos"] == 1 and row["collect"]["n"] == row["attempts"]
        with DatasetReader(tmp_path / "lift" / arm / "data") as reader:
            attrs = [reader.episode_attrs(k) for k in reader]
        assert {a["operator"] for a in attrs} == {"force"}  # the same senses in both
        assert {a["feedback"] for a in attrs} == {feedback}
        assert row["full"]["n"] == 1 and row["partial"]["n"] in (0, 1)
        config = load_checkpoint(row["ckpt"])["config"]
        assert list(config["camera_keys"]) == ["camera/agentview", "camera/wrist"]
        assert list(config["state_keys"]) == ["robot/qpos", "robot/gripper"]  # paper inputs
    assert "95.0" in out["table"] and "60.0" in out["table"]
    assert any(n.startswith("lift: feedback changes policy success") for n in out["notes"])
    assert out["wall_seconds"] > 0 and out["cpus"] >= 1

    # saved one task at a time (paper-sized tasks take hours each): merged, a re-run replaces
    wipe = run_imitation_experiment(n_demos=1, steps=5, episodes=1, out_dir=tmp_path / "w",
                                    tasks=("wipe",), progress=False, max_seconds=0.3)
    results = tmp_path / "results"
    save_results(wipe, results)
    save_results(out, results)
    json_file, markdown = save_results(out, results)
    saved = json.loads(json_file.read_text())["rows"]
    assert [(r["task"], r["arm"]) for r in saved] == [
        ("lift", "ff"), ("lift", "regular"), ("wipe", "ff"), ("wipe", "regular")]
    assert saved[0]["successes"] == rows["ff"]["successes"] and saved[0]["run"]["steps"] == 3
    text = markdown.read_text()
    assert "| lift, panda | on |" in text and "no successful demonstrations" in text
    assert "lift: feedback changes policy success" in text and "N = 1 demonstrations" in text
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- imitation:begin -->\nstale\n<!-- imitation:end -->\nend\n")
    update_readme(readme, text.rstrip("\n"), section="imitation")
    assert "stale" not in readme.read_text() and "| wipe, panda | off |" in readme.read_text()
    # `acef experiment report` rebuilds the section from the saved rows, beside the table
    markdown.unlink()
    ablation = Path(__file__).parents[1] / "docs" / "experiments" / "ablation.json"
    (results / "ablation.json").write_text(ablation.read_text())
    readme.write_text("<!-- experiments:begin -->\n<!-- experiments:end -->\n"
                      "<!-- imitation:begin -->\nstale\n<!-- imitation:end -->\n")
    run = acef_cli("experiment", "report", "--results", str(results), "--readme", str(readme))
    assert run.returncode == 0, run.stderr
    assert markdown.read_text() == text
    rebuilt = readme.read_text()
    assert "| `ablation` (Table I) |" in rebuilt and "| lift, panda | on |" in rebuilt
    assert "stale" not in rebuilt


def test_no_successful_demonstrations_is_reported_not_trained(tmp_path):
    """Attempts cut at 0.3 s of simulated time cannot wipe anything: nothing to train on."""
    out = run_imitation_experiment(n_demos=1, steps=5, episodes=1, out_dir=tmp_path,
                                   tasks=("wipe",), progress=False, max_seconds=0.3)
    for row in out["rows"]:
        assert row["skipped"] == "no successful demonstrations (0 of 3 attempts), no policy"
        assert "full" not in row and not (tmp_path / "wipe" / row["arm"] / "policy.pt").exists()
    assert "no successful demonstrations" in out["table"] and "0.0 [0, 56] / 100.0" in out["table"]


def test_the_contact_estimate_is_an_input_only_when_asked(lift_recording, tmp_path):
    """The default inputs stay the paper's (with force: feedback was on); `contact=True` adds
    the follower's estimate; a dataset from before it existed trains as before, and asking it
    for the estimate names the key and the way round."""
    path, _ = lift_recording
    fit = train(path, "tiny", 1, tmp_path / "c.pt", contact=True, progress=False)
    assert fit["inputs"]["state"] == ["robot/qpos", "robot/gripper", "force/tracking_error",
                                      "force/tracking_factor", "force/contact_estimate"]
    _without(path, tmp_path / "old", "force/contact_estimate")
    fit = train(tmp_path / "old", "tiny", 1, tmp_path / "p.pt", progress=False)
    assert "force/contact_estimate" not in fit["inputs"]["state"]
    with pytest.raises(InputError, match=r"no 'force/contact_estimate'.*without --contact"):
        train(tmp_path / "old", "tiny", 1, tmp_path / "q.pt", contact=True, progress=False)


class WatchedDemonstration(ReplayedDemonstration):
    """A replayed demonstration that keeps the contact estimate of every observation."""

    def __init__(self, actions: np.ndarray, joints: int):
        super().__init__(actions, joints)
        self.seen: list[np.ndarray] = []

    def act(self, obs: dict) -> np.ndarray:
        self.seen.append(np.array(obs["force/contact_estimate"]))
        return super().act(obs)


def test_a_rollout_observes_the_contact_estimate_as_a_recording_does(lift_recording):
    """What a rollout hands the policy as `force/contact_estimate` is the follower's own
    observer after the last physics step of the held command (the instant a recorded frame
    stores), on the follower that recording seed s built: stepping a fresh instance of that
    seed by hand gives the same numbers."""
    from acef.learn.sim import Instance

    path, _ = lift_recording
    with DatasetReader(path) as reader:
        ep = reader.read_episode(reader.numbers[0], ["action/q_target", "action/gripper",
                                                     "force/contact_estimate"])
    frames, seed = ep["frames"], ep["attrs"]["seed"]
    actions = np.concatenate([frames["action/q_target"], frames["action/gripper"]], 1)
    demo = WatchedDemonstration(actions, 7)
    rollout(demo, "lift", seed, "panda", horizon_s=len(actions) / 20.0)
    inst = Instance("lift", seed, "panda")
    f = inst.follower
    every = round(1.0 / (20.0 * f.dt))
    for t, seen in enumerate(demo.seen):
        np.testing.assert_array_equal(seen, f.observer.force, err_msg=f"tick {t}")
        f.set_gripper(float(actions[t, 7]))
        for _ in range(every):
            f.step(actions[t, :7], np.zeros(7))
    # the estimate is not all zeros: replaying the grasp and lift loads the arm
    assert np.linalg.norm(np.stack(demo.seen), axis=1).max() > 1.0
