"""acef.learn: ACT on scripted Lift demonstrations, on the CPU, in a few minutes.

The expensive parts (20 demonstrations, one training run) are module fixtures shared by the
tests that need them. Needs the optional `learn` extra (torch); skipped without it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from acef.errors import InputError  # noqa: E402
from acef.experiments.imitation import run_imitation_experiment  # noqa: E402
from acef.learn.act import ACT, TemporalEnsembler, act_loss, tiny_config  # noqa: E402
from acef.learn.data import DemoDataset  # noqa: E402
from acef.learn.evaluate import (  # noqa: E402
    EVAL_SEED,
    ConstantPolicy,
    RandomPolicy,
    evaluate,
    evaluate_policy,
)
from acef.learn.scripted import CONTACT_FACTOR, scripted_lift_demos  # noqa: E402
from acef.learn.sim import Instance  # noqa: E402
from acef.learn.teleop import teleop_demos  # noqa: E402
from acef.learn.train import load_checkpoint, load_policy, log_path, train  # noqa: E402
from acef.record.hdf5 import DatasetReader, dataset_info  # noqa: E402

TRAIN_STEPS = 800


@pytest.fixture(scope="module")
def lift_demos(tmp_path_factory: pytest.TempPathFactory) -> dict:
    return scripted_lift_demos(20, tmp_path_factory.mktemp("lift20"), seed=0, progress=False)


@pytest.fixture(scope="module")
def few_demos(tmp_path_factory: pytest.TempPathFactory) -> dict:
    return scripted_lift_demos(3, tmp_path_factory.mktemp("lift3"), seed=500, feedback=False,
                               progress=False)


@pytest.fixture(scope="module")
def trained(lift_demos: dict, tmp_path_factory: pytest.TempPathFactory) -> dict:
    ckpt = tmp_path_factory.mktemp("ckpt") / "policy.pt"
    return train(lift_demos["path"], "tiny", TRAIN_STEPS, ckpt, log_every=100, threads=1,
                 progress=False)


def test_scripted_demos_are_successful_acef_datasets(lift_demos: dict) -> None:
    info = dataset_info(lift_demos["path"])
    assert info["episodes"] == 20 and info["successes"] == 20
    assert lift_demos["attempts"] >= 20 and lift_demos["seeds"][0] == 0
    assert not any(k.startswith("camera/") for k in info["features"])
    with DatasetReader(lift_demos["path"]) as reader:
        ep = reader.read_episode(0)
        assert reader.env_args["env_kwargs"]["record_hz"] == 20.0
        assert reader.episode_attrs(0)["feedback"] is True
    frames = ep["frames"]
    np.testing.assert_array_equal(
        ep["actions"], np.concatenate([frames["action/q_target"], frames["action/gripper"]], 1))
    assert frames["object/pose"].shape[1] == 4
    # the gripper closes once and stays closed; the cube ends up lifted
    assert frames["action/gripper"][0, 0] == 0.0 and frames["action/gripper"][-1, 0] == 1.0
    assert frames["object/pose"][-1, 2] > frames["object/pose"][0, 2] + 0.04


def test_training_loss_falls_on_a_few_demos(few_demos: dict, tmp_path) -> None:
    out = train(few_demos["path"], "tiny", 60, tmp_path / "p.pt", log_every=20, threads=1,
                progress=False)
    log = [json.loads(line) for line in log_path(tmp_path / "p.pt").read_text().splitlines()]
    assert [r["step"] for r in log] == [20, 40, 60]
    assert log[-1]["loss"] < 0.5 * log[0]["loss"]
    assert out["final"]["loss"] < 0.2 * out["first_loss"]
    assert out["episodes"] == 3


def test_checkpoint_reloads_to_identical_actions(trained: dict, lift_demos: dict) -> None:
    a, b = load_policy(trained["ckpt"]), load_policy(trained["ckpt"])
    with DatasetReader(lift_demos["path"]) as reader:
        frames = reader.read_episode(3)["frames"]
    for t in (0, 10, 30):
        obs = {k: frames[k][t] for k in a.state_slices}
        np.testing.assert_array_equal(a.predict_chunk(obs), b.predict_chunk(obs))
        np.testing.assert_array_equal(a.act(obs), b.act(obs))
    payload = load_checkpoint(trained["ckpt"])
    assert payload["step"] == TRAIN_STEPS and payload["optimizer"]["state"]


def test_resume_continues_exactly(few_demos: dict, tmp_path) -> None:
    straight = train(few_demos["path"], "tiny", 20, tmp_path / "a.pt", log_every=5, threads=1,
                     progress=False)
    train(few_demos["path"], "tiny", 10, tmp_path / "b.pt", log_every=5, threads=1,
          progress=False)
    resumed = train(few_demos["path"], None, 20, tmp_path / "b.pt", resume=True, log_every=5,
                    threads=1, progress=False)
    assert resumed["start_step"] == 10 and resumed["steps"] == 20
    a, b = load_checkpoint(tmp_path / "a.pt"), load_checkpoint(tmp_path / "b.pt")
    assert b["step"] == 20
    for key, value in a["model"].items():
        torch.testing.assert_close(b["model"][key], value, rtol=0, atol=1e-6)
    steps = {int(s["step"]) for s in b["optimizer"]["state"].values()}
    assert steps == {20}
    assert straight["final"]["loss"] == pytest.approx(resumed["final"]["loss"], abs=1e-5)
    lines = log_path(tmp_path / "b.pt").read_text().splitlines()
    log = [json.loads(line)["step"] for line in lines]
    assert log == [5, 10, 15, 20]
    with pytest.raises(ValueError, match="different from the checkpoint"):
        train(few_demos["path"], tiny_config(chunk=5), 30, tmp_path / "b.pt", resume=True)


def test_policy_lifts_on_held_out_seeds_unlike_baselines(trained: dict) -> None:
    result = evaluate(trained["ckpt"], "lift", episodes=10, seed=EVAL_SEED, progress=False)
    policy = load_policy(trained["ckpt"])
    horizon = result["horizon_s"]
    zero = evaluate_policy(ConstantPolicy(policy), "lift", 5, horizon_s=horizon, progress=False)
    rand = evaluate_policy(RandomPolicy(policy), "lift", 5, horizon_s=horizon, progress=False)
    print(f"ACT {result['success_rate']:.0%}, zero-action {zero['success_rate']:.0%}, "
          f"random {rand['success_rate']:.0%}; trained {trained['wall_seconds']:.1f} s")
    # measured here: ACT 10/10 (800 steps), both baselines 0/5
    assert result["success_rate"] >= 0.6
    assert result["success_rate"] >= max(zero["success_rate"], rand["success_rate"]) + 0.5


def test_force_channels_as_extra_state(lift_demos: dict, tmp_path) -> None:
    """The feedback operator closes when the cue rises; a policy may read the same cue."""
    with DatasetReader(lift_demos["path"]) as reader:
        factors = [reader.read_episode(k, ["force/factor"])["frames"]["force/factor"].max()
                   for k in reader]
    assert min(factors) > CONTACT_FACTOR
    cfg = tiny_config(state_keys=(*tiny_config().state_keys, "force/delta_ee", "force/factor"))
    train(lift_demos["path"], cfg, 3, tmp_path / "f.pt", threads=1, progress=False)
    assert load_policy(tmp_path / "f.pt").state_slices["force/factor"] == slice(16, 17)
    result = evaluate(tmp_path / "f.pt", episodes=1, horizon_s=0.5, progress=False)
    assert result["per_episode"][0]["ticks"] == 10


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
    cfg = tiny_config(camera_keys=("camera/agentview", "camera/wrist"), chunk=4, d_model=32,
                      ff_dim=64, enc_layers=1, dec_layers=1, vae_layers=1)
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


def test_dataset_chunks_pad_past_the_episode_end(few_demos: dict) -> None:
    cfg = tiny_config()
    ds = DemoDataset(few_demos["path"], cfg.state_keys, cfg.action_keys, chunk=10)
    length = len(ds.actions[0])
    last = ds[length - 3]
    assert last["is_pad"].tolist() == [False] * 3 + [True] * 7
    torch.testing.assert_close(last["actions"][3:], last["actions"][2].expand(7, -1))
    np.testing.assert_allclose(ds.stats.norm_state(np.concatenate(ds.states)).mean(0), 0,
                               atol=1e-9)
    with pytest.raises(InputError, match="no keys"):
        DemoDataset(few_demos["path"], ("robot/nothing",), cfg.action_keys, 10)


IMAGE_SCRIPT = textwrap.dedent("""
    import json, sys
    from acef.learn.scripted import scripted_lift_demos
    from acef.learn.train import train
    from acef.learn.evaluate import evaluate
    out = sys.argv[1]
    try:
        scripted_lift_demos(1, out + "/data", seed=0, image_size=(32, 32), progress=False)
    except RuntimeError as exc:
        if "offscreen rendering failed" in str(exc):
            print("NO_GL")
            sys.exit(0)
        raise
    fit = train(out + "/data", "tiny_images", 3, out + "/p.pt", threads=1, progress=False)
    res = evaluate(out + "/p.pt", episodes=1, horizon_s=0.5, videos=out + "/videos",
                   n_videos=1, progress=False)
    print(json.dumps({"loss": fit["final"]["loss"], "video": res["per_episode"][0]["video"],
                      "ticks": res["per_episode"][0]["ticks"]}))
""")


def test_image_policy_trains_and_records_a_video(tmp_path) -> None:
    """Rendering needs MUJOCO_GL before mujoco is imported: a fresh interpreter."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL") or "egl"}
    run = subprocess.run([sys.executable, "-c", IMAGE_SCRIPT, str(tmp_path)], env=env,
                         capture_output=True, text=True, timeout=300, check=False)
    assert run.returncode == 0, run.stderr[-3000:]
    if "NO_GL" in run.stdout:
        pytest.skip("no offscreen OpenGL here")
    result = json.loads(run.stdout.strip().splitlines()[-1])
    assert np.isfinite(result["loss"]) and result["ticks"] == 10
    with DatasetReader(tmp_path / "data") as reader:
        frames = reader.read_episode(0, ["camera/agentview", "camera/wrist"])["frames"]
    assert frames["camera/agentview"].shape[1:] == (32, 32, 3)
    assert frames["camera/wrist"].std() > 1.0  # a rendered picture, not a blank
    assert os.path.getsize(result["video"]) > 1000


def test_imitation_experiment_smoke(tmp_path) -> None:
    out = run_imitation_experiment(n_demos=1, steps=5, episodes=1, out_dir=tmp_path,
                                   tasks=("lift", "wipe"), progress=False, source="scripted")
    rows = {(r["task"], r["arm"]): r for r in out["rows"]}
    assert rows[("wipe", "ff")]["skipped"]
    for arm in ("ff", "regular"):
        row = rows[("lift", arm)]
        assert row["demos"] == 1 and 0.0 <= row["full"] <= 1.0 and row["partial"] is None
        assert row["paper"]["full"] == {"ff": 95.0, "regular": 60.0}[arm]
    assert "95.0" in out["table"] and "not run" in out["table"]
    assert any("lift: feedback changes full success" in n for n in out["notes"])


def test_teleop_demos_record_the_policy_keys(tmp_path) -> None:
    """Simulated operators through the leader: successful attempts only, the rollout keys."""
    info = teleop_demos("lift", 2, tmp_path / "d", feedback=False, seed=0, progress=False)
    assert info["attempts"] == 2 and info["strategy"] == "vision"
    assert info["demos"] == len(info["seeds"]) == len(info["demo_times_s"])
    assert info["success_rate"] == info["demos"] / 2 and len(info["times_s"]) == 2
    assert info["demos"] >= 1  # the vision operator lifts the cube on these seeds
    data = dataset_info(tmp_path / "d")
    assert data["episodes"] == data["successes"] == info["demos"]
    rollout_keys = set(Instance("lift", EVAL_SEED).observe())
    assert rollout_keys <= set(data["features"])
    with DatasetReader(tmp_path / "d") as reader:
        assert float(reader.env_args["env_kwargs"]["record_hz"]) == 20.0
        frames = reader.read_episode(0, ["action/gripper", "time"])["frames"]
        assert np.allclose(np.diff(frames["time"][:, 0]), 0.05)
        assert frames["action/gripper"].max() > 0.5  # the operator closed the trigger
        assert reader.episode_attrs(0)["operator"] == "simulated/vision"


def test_imitation_experiment_teleop_end_to_end(tmp_path) -> None:
    """The default path: operator-collected lift demos, both arms trained and evaluated."""
    out = run_imitation_experiment(n_demos=2, steps=5, episodes=1, out_dir=tmp_path,
                                   tasks=("lift",), progress=False)
    assert out["source"] == "teleop"
    rows = {r["arm"]: r for r in out["rows"]}
    for arm in ("ff", "regular"):
        row = rows[arm]
        assert row["demonstrator"] == "teleop" and row["attempts"] == 2
        assert 0.0 <= row["collect_rate"] <= 1.0 and row["time_mean"] > 0
        if row["demos"]:
            assert 0.0 <= row["full"] <= 1.0 and row["partial"] is None
        else:
            assert "no successful demonstrations" in row["skipped"]
    assert "96.0" in out["table"]
    assert any("lift ff: collection" in n for n in out["notes"])


def test_no_successful_demonstrations_is_reported_not_trained(tmp_path) -> None:
    """Attempts cut at 0.3 s of simulated time cannot wipe anything: nothing to train on."""
    out = run_imitation_experiment(n_demos=3, steps=5, episodes=1, out_dir=tmp_path,
                                   tasks=("wipe",), progress=False, max_seconds=0.3)
    for row in out["rows"]:
        assert row["skipped"] == "no successful demonstrations (0 of 3 attempts)"
        assert "full" not in row and not (tmp_path / "wipe" / row["arm"] / "policy.pt").exists()
    assert "no successful demonstrations" in out["table"] and "0.0 / 100.0" in out["table"]
