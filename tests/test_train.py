"""Train, resume, evaluate and predict end to end on a tiny synthetic dataset, through the CLI."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import predictor
from mcenv import MotionCode
from predictor.video import write_video

CODES = {"slide": "101-0-01-00-0", "bounce": "101-1-01-00-0"}
NOUNS = {"slide": ["cup"], "bounce": ["knife", "board"]}
TINY = ["--variant", "tiny", "--frames", "8", "--size", "32", "--batch-size", "4",
        "--threads", "1", "--freeze-epochs", "1"]  # fmt: skip


def _clip(kind: str, rng: np.random.Generator, n: int = 12, side: int = 40) -> np.ndarray:
    """A bright square on a dark field: sliding right once, or bouncing up and down twice."""
    frames = np.full((n, side, side, 3), 20, np.uint8)
    x0, y0 = rng.integers(4, 10, size=2)
    for t in range(n):
        if kind == "slide":
            x, y = x0 + 2 * t, y0 + 10
        else:
            x, y = x0 + 10, y0 + int(10 * abs(np.sin(2 * np.pi * 2 * t / n)))
        frames[t, y : y + 8, x : x + 8] = (230, 200, 40)
    return frames


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("data")
    rng = np.random.default_rng(0)
    rows = []
    for i in range(24):
        kind = ("slide", "bounce")[i % 2]
        vid = f"clip{i:03d}_ego"
        write_video(root / "videos" / f"{vid}.mp4", _clip(kind, rng), 6.0)
        code = MotionCode.parse(CODES[kind])
        rows.append({"uid": vid, "participant_id": "SIMT", "video_id": vid,
                     "narration": kind, "start_timestamp": "00:00:00.00",
                     "stop_timestamp": "00:00:01.83", "start_frame": 1, "stop_frame": 12,
                     "verb": kind, "verb_class": i % 2, "noun": NOUNS[kind][0], "noun_class": 0,
                     "all_nouns": repr(NOUNS[kind]), "all_noun_classes": "[0]",
                     "motion_code": str(code), "task": kind, "camera": "ego",
                     "split": "test" if i >= 16 else "train"})  # fmt: skip
    with (root / "manifest.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return root


def _cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "predictor", *args],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )


@pytest.fixture(scope="module")
def run(dataset, tmp_path_factory) -> Path:
    """Two epochs, the first with the flow backbone (initialised from a checkpoint) frozen."""
    from predictor.i3d import build_i3d

    out = tmp_path_factory.mktemp("run")
    init = out / "flow_init.pt"
    torch.save(build_i3d("tiny", in_channels=2, num_classes=400).state_dict(), init)
    r = _cli("train", "--data", str(dataset), "--out", str(out), "--epochs", "2",
             "--flow-init", str(init), *TINY)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    return out


def test_train_writes_resumable_checkpoints(run, dataset):
    for name in ("baseline", "nouns"):
        state = torch.load(run / name / "checkpoint.pt", weights_only=False)
        assert state["epoch"] == 1
        assert {"model", "optimizer", "scheduler", "config", "data_fingerprint"} <= set(state)
        history = json.loads((run / name / "history.json").read_text())
        assert [h["frozen"] for h in history] == [True, False]
        assert all(np.isfinite(h["loss"]) for h in history)
    before = torch.load(run / "baseline" / "checkpoint.pt", weights_only=False)["model"]
    r = _cli(
        "train",
        "--data",
        str(dataset),
        "--out",
        str(run),
        "--epochs",
        "3",
        "--resume",
        "--nouns",
        "off",
        *TINY,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    state = torch.load(run / "baseline" / "checkpoint.pt", weights_only=False)
    assert state["epoch"] == 2 and len(state["history"]) == 3
    changed = [k for k in before if not torch.equal(before[k], state["model"][k])]
    assert changed, "resumed training did not update any weight"


def test_a_run_killed_mid_epoch_resumes_to_the_same_weights(dataset, tmp_path, monkeypatch):
    from predictor import train as trainer
    from predictor.config import TrainConfig

    recipe = dict(data=str(dataset), variant="tiny", frames=8, size=32, batch_size=4, threads=1,
                  freeze_epochs=1, epochs=2, nouns="off", checkpoint_minutes=0.0)  # fmt: skip
    (whole,) = trainer.train(TrainConfig(out=str(tmp_path / "whole"), **recipe))
    real_save, saved = trainer.save_atomic, []

    def save_then_die(obj: dict, path: Path) -> None:
        real_save(obj, path)
        saved.append(obj["partial"])
        if len(saved) == 6:  # 4 batches an epoch: the 2nd mid-epoch save of epoch 2
            raise KeyboardInterrupt

    monkeypatch.setattr(trainer, "save_atomic", save_then_die)
    with pytest.raises(KeyboardInterrupt):
        trainer.train(TrainConfig(out=str(tmp_path / "cut"), **recipe))
    monkeypatch.setattr(trainer, "save_atomic", real_save)
    assert saved[3] is None and saved[5] == {"epoch": 1, "batches": 2, "losses": saved[5]["losses"]}
    (cut,) = trainer.train(TrainConfig(out=str(tmp_path / "cut"), resume=True, **recipe))
    a, b = (torch.load(p, weights_only=False) for p in (whole, cut))
    assert b["partial"] is None and b["epoch"] == 1
    assert [h["loss"] for h in a["history"]] == [h["loss"] for h in b["history"]]
    for name, value in a["model"].items():
        assert torch.equal(value, b["model"][name]), name


def test_bf16_training_keeps_fp32_weights_and_steps_near_the_fp32_run(dataset, tmp_path):
    """bf16 autocast is a speed option: the weights stay fp32 and one epoch moves them about as
    fp32 does (bf16 keeps 8 bits of mantissa, so not to the bit)."""
    from predictor import train as trainer
    from predictor.config import TrainConfig

    recipe = dict(data=str(dataset), variant="tiny", frames=8, size=32, batch_size=4, threads=1,
                  freeze_epochs=0, epochs=1, nouns="off", seed=3)  # fmt: skip
    (fp32,) = trainer.train(TrainConfig(out=str(tmp_path / "fp32"), **recipe))
    (bf16,) = trainer.train(TrainConfig(out=str(tmp_path / "bf16"), bf16=True, **recipe))
    a, b = (torch.load(p, weights_only=False) for p in (fp32, bf16))
    assert b["config"]["bf16"] and not a["config"]["bf16"]
    assert all(v.dtype == a["model"][k].dtype for k, v in b["model"].items())
    assert np.isfinite(b["history"][0]["loss"])
    assert abs(a["history"][0]["loss"] - b["history"][0]["loss"]) < 0.05 * a["history"][0]["loss"]
    assert any(not torch.equal(v, a["model"][k]) for k, v in b["model"].items())


def test_a_non_finite_loss_stops_training_before_the_step(dataset, tmp_path, monkeypatch):
    from predictor import train as trainer
    from predictor.config import TrainConfig

    recipe = dict(data=str(dataset), variant="tiny", frames=8, size=32, batch_size=4, threads=1,
                  freeze_epochs=0, nouns="off", out=str(tmp_path))  # fmt: skip
    (ckpt,) = trainer.train(TrainConfig(**recipe, epochs=1))
    good = torch.load(ckpt, weights_only=False)
    real = trainer.code_loss
    monkeypatch.setattr(trainer, "code_loss", lambda *a: real(*a) * float("nan"))
    with pytest.raises(FloatingPointError, match="epoch 2, batch 1"):
        trainer.train(TrainConfig(**recipe, epochs=2, resume=True))
    kept = torch.load(ckpt, weights_only=False)
    assert kept["epoch"] == 0
    assert all(torch.equal(v, good["model"][k]) for k, v in kept["model"].items())


def test_cpu_bf16_support_reads_the_cpu_flags():
    from predictor.train import cpu_bf16_support

    zen4 = "processor\t: 0\nflags\t\t: fpu sse avx2 avx512f avx512_bf16 avx512_vnni\n"
    avx2 = "processor\t: 0\nflags\t\t: fpu sse avx2 fma\n"
    assert cpu_bf16_support(zen4) is True
    assert cpu_bf16_support("flags : fpu amx_bf16 amx_tile") is True
    assert cpu_bf16_support(avx2) is False
    assert cpu_bf16_support("") is False
    assert cpu_bf16_support() in (True, False, None)


def test_eval_writes_the_papers_table(run, dataset, tmp_path):
    r = _cli("eval", "--data", str(dataset), "--checkpoint", str(run), "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr[-2000:]
    result = json.loads((tmp_path / "results.json").read_text())
    assert result["n_clips"] == 8
    assert set(result["table"]) == {"Baseline", "Nouns", "Nouns (20% noise)", "Nouns only"}
    assert set(result["table"]["Nouns"]) == {"RGB", "Flow", "Fused"}
    for block in result["table"].values():
        for stream in block.values():
            assert all(0.0 <= v <= 100.0 for v in stream.values())
    assert set(result["per_task"]) == {"slide", "bounce"}
    assert len(list(tmp_path.glob("confusion_*.png"))) == 5
    assert "| **Nouns (20% noise)** |" in (tmp_path / "results.md").read_text()


def test_predict_from_python_and_cli(run, dataset):
    model = predictor.load(run)
    frames = _clip("bounce", np.random.default_rng(5))
    p = model.predict(frames, nouns=["knife"], fps=6.0)
    assert p.model == "nouns" and p.stream == "fused"
    assert isinstance(p.code, MotionCode)
    for comp, probs in p.probabilities.items():
        assert sum(probs.values()) == pytest.approx(1.0, abs=1e-4), comp
    assert model.predict(frames).model == "baseline"
    r = _cli(
        "predict",
        str(dataset / "videos" / "clip001_ego.mp4"),
        "--checkpoint",
        str(run),
        "--nouns",
        "knife,board",
        "--json",
    )
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    assert MotionCode.parse(out["code"]) and out["model"] == "nouns"


def test_bad_inputs_are_one_line_and_status_2(run, tmp_path):
    bad_video = tmp_path / "bad.mp4"
    bad_video.write_bytes(b"not a video at all")
    wrong = tmp_path / "wrong.pt"
    state = torch.load(run / "baseline" / "checkpoint.pt", weights_only=False)
    key = next(k for k in state["model"] if k.endswith("heads.heads.0.weight"))
    state["model"][key] = torch.zeros(7, 3)
    torch.save(state, wrong)
    cases = [
        (("predict", str(bad_video), "--checkpoint", str(run)), "bad.mp4"),
        (("predict", str(bad_video), "--checkpoint", str(wrong)), "shape"),
        (("predict", str(bad_video), "--checkpoint", str(tmp_path / "none")), "no such run"),
        (("train", "--data", str(tmp_path / "nowhere"), "--out", str(tmp_path)), "nowhere"),
    ]
    for args, needle in cases:
        r = _cli(*args)
        assert r.returncode == 2, (args, r.stderr)
        assert r.stderr.count("\n") == 1 and needle in r.stderr, r.stderr
        assert "Traceback" not in r.stderr


def test_torchrun_two_cpu_processes_on_gloo(dataset, tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2",
           "--master-port", "29517", "-m", "predictor", "train", "--data", str(dataset),
           "--out", str(tmp_path), "--epochs", "1", "--nouns", "off", *TINY]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    state = torch.load(tmp_path / "baseline" / "checkpoint.pt", weights_only=False)
    assert state["epoch"] == 0 and np.isfinite(state["history"][0]["loss"])


def test_a_cached_dataset_keeps_the_cut_clip_and_gives_the_same_items(dataset):
    from predictor.data import ClipDataset, read_annotations
    from predictor.flow import FlowSpec, default_method

    records = read_annotations(dataset / "manifest.csv")[:3]
    kw = dict(frames=8, size=32, train=True, crop="motion",
              flow_spec=FlowSpec(default_method(), 6.0, 40))  # fmt: skip
    cached = ClipDataset(records, dataset, cache=True, **kw)
    fresh = ClipDataset(records, dataset, cache=False, **kw)
    for epoch in (0, 1):
        cached.set_epoch(epoch)
        fresh.set_epoch(epoch)
        for i in range(len(records)):
            a, b = cached[i], fresh[i]
            assert a.keys() == b.keys()
            for key in ("rgb", "flow", "target"):
                assert torch.equal(a[key], b[key]), (epoch, i, key)
    rgb, flow, gain = cached._memory[0]
    assert len(rgb) == len(flow) == 8 and rgb.shape[1] == rgb.shape[2] == round(32 * 1.15)
    assert rgb.shape[1:3] == flow.shape[1:3] and gain.shape == (2,)


def test_a_clip_resized_once_cuts_to_the_tensors_the_whole_path_gives():
    """What a dataset keeps between epochs (``scale_clip``) and cuts per epoch
    (``scaled_tensors``) gives, to the bit, what resizing and cutting in one go does
    (``model_tensors``, the prediction path), for any box position and mirror."""
    from predictor.data import TRAIN_SCALE, model_tensors, scale_clip, scaled_tensors

    rng = np.random.default_rng(0)
    for h, w, size in ((40, 40, 32), (37, 52, 32), (90, 70, 64)):
        rgb = rng.integers(0, 256, (6, h, w, 3), dtype=np.uint8)
        flow = rng.normal(0.0, 0.4, (6, h, w, 2)).astype(np.float32)
        for scale in (1.0, TRAIN_SCALE):
            kept = scale_clip(rgb, flow, size, scale)
            for at, flip in (((0.5, 0.5), False), ((0.0, 1.0), True), (tuple(rng.random(2)), True)):
                whole = model_tensors(rgb, flow, size, (scale, *at), flip)
                cut = scaled_tensors(kept, size, at, flip)
                assert whole.keys() == cut.keys() == {"rgb", "flow"}
                for key in whole:
                    assert cut[key].shape == (3 if key == "rgb" else 2, 6, size, size)
                    assert torch.equal(whole[key], cut[key]), (h, w, scale, at, flip, key)
            assert kept.rgb.shape[1:3] == model_shape(h, w, size, scale)
    only_flow = scale_clip(None, flow, 64, 1.0)
    assert only_flow.rgb is None and set(scaled_tensors(only_flow, 64, (0.5, 0.5), False)) == {
        "flow"
    }


def model_shape(h: int, w: int, size: int, scale: float) -> tuple[int, int]:
    factor = size * scale / min(h, w)
    return max(size, round(h * factor)), max(size, round(w * factor))


def test_a_motion_crop_run_reads_clips_the_same_way_in_training_and_prediction(dataset, tmp_path):
    from predictor.data import ClipDataset, prepare_inputs, read_annotations
    from predictor.runs import load_checkpoint, run_flow_spec
    from predictor.video import read_video

    r = _cli("train", "--data", str(dataset), "--out", str(tmp_path), "--epochs", "1",
             "--nouns", "off", "--crop", "motion", "--crop-source", "40", "--streams", "rgb",
             *TINY)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    model = load_checkpoint(tmp_path / "baseline" / "checkpoint.pt")
    assert model.config["crop"] == "motion" and model.flow["size"] == 40  # flow at the source
    spec = run_flow_spec(model)
    records = read_annotations(dataset / "manifest.csv")
    record = next(r for r in records if r.split == "test" and r.narration == "bounce")  # local
    cfg = model.config
    loaded = ClipDataset([record], dataset, cfg["frames"], cfg["size"], cfg["fps"], ("rgb",),
                         flow_spec=spec, crop="motion")[0]  # fmt: skip
    frames, fps = read_video(dataset / "videos" / f"{record.video_id}.mp4")
    given = predictor.load(tmp_path).inputs(frames, fps=fps)
    assert given["rgb"].shape == (1, 3, 8, 32, 32)
    assert torch.equal(given["rgb"][0], loaded["rgb"])
    # A square bouncing near a corner of a textured field: the motion box is that corner.
    textured = np.repeat(np.random.default_rng(1).integers(0, 255, (1, 40, 40, 3), np.uint8), 12, 0)
    for t in range(12):
        y = 4 + int(6 * abs(np.sin(2 * np.pi * 2 * t / 12)))
        textured[t, y : y + 6, 28:34] = (230, 200, 40)
    cropped = predictor.load(tmp_path).inputs(textured, fps=6.0)["rgb"][0]
    motion = prepare_inputs(textured, spec.compute(textured), 8, 32, ("rgb",), crop="motion")
    centre = prepare_inputs(textured, None, 8, 32, ("rgb",))
    assert torch.equal(cropped, motion["rgb"]) and not torch.equal(cropped, centre["rgb"])
    r = _cli("eval", "--data", str(dataset), "--checkpoint", str(tmp_path), "--out",
             str(tmp_path / "eval"))  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
