"""Video reading, writing, resampling and scaling, on small synthetic moving-square clips; and
any user video end to end: formats, frame rates by timestamps, sizes, windows, bad clips."""

import bisect
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
import torch
from video_fixtures import SIZE, render_episode

from predictor.video import (
    TIME_TOLERANCE,
    VideoError,
    read_clip,
    read_frames,
    read_video,
    resample,
    resize_frames,
    sample_frames,
    sample_indices,
    to_model_rgb,
    window_spans,
    write_video,
)


def moving_square(num_frames=12, size=64, step=2):
    """A white square sliding right over a dark grey background, with a red left border."""
    frames = np.full((num_frames, size, size, 3), 40, np.uint8)
    frames[:, :, :4] = (200, 0, 0)
    for t in range(num_frames):
        frames[t, 20:36, 8 + step * t : 24 + step * t] = 255
    return frames


def test_write_then_read_round_trip(tmp_path):
    frames = moving_square()
    path = write_video(tmp_path / "clip.mp4", frames, fps=12.0)
    decoded, fps = read_video(path)
    assert decoded.shape == frames.shape and decoded.dtype == np.uint8
    assert fps == pytest.approx(12.0)
    mse = np.mean((decoded.astype(float) - frames) ** 2)
    assert 10 * np.log10(255**2 / mse) > 25
    # RGB order survives the BGR codec: the left border stays red.
    assert decoded[0, 32, 1, 0] > 150 and decoded[0, 32, 1, 2] < 60
    assert not [p for p in tmp_path.iterdir() if p.name != "clip.mp4"]


def test_write_refuses_bad_input(tmp_path):
    with pytest.raises(ValueError, match="uint8"):
        write_video(tmp_path / "a.mp4", moving_square().astype(np.float32), 6.0)
    with pytest.raises(ValueError, match=r"\.mp4"):
        write_video(tmp_path / "a.avi", moving_square(), 6.0)
    with pytest.raises(ValueError, match="fps"):
        write_video(tmp_path / "a.mp4", moving_square(), 0.0)
    with pytest.raises(ValueError, match="even frame sizes, got 47x33"):
        write_video(tmp_path / "a.mp4", np.zeros((2, 33, 47, 3), np.uint8), 6.0)
    assert not list(tmp_path.iterdir())


def test_missing_corrupt_and_short_videos_name_the_file(tmp_path):
    with pytest.raises(VideoError, match=r"nothere\.mp4: file not found"):
        read_video(tmp_path / "nothere.mp4")
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"this is not a video" * 50)
    with pytest.raises(VideoError, match=r"junk\.mp4: .*(corrupt|cannot)"):
        read_video(junk)
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    with pytest.raises(VideoError, match="empty.mp4"):
        read_video(empty)
    short = write_video(tmp_path / "short.mp4", moving_square(3), 6.0)
    with pytest.raises(VideoError, match=r"short\.mp4: too short, 3 frames \(need 8\)"):
        read_video(short, min_frames=8)
    assert issubclass(VideoError, ValueError)


def test_truncated_video_is_an_error(tmp_path):
    good = write_video(tmp_path / "good.mp4", moving_square(), 6.0)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(good.read_bytes()[:200])
    with pytest.raises(VideoError, match="cut.mp4"):
        read_video(cut)


def test_sample_indices_are_uniform_in_time():
    assert sample_indices(30, 30.0, 6.0).tolist() == [0, 5, 10, 15, 20, 25]
    assert sample_indices(31, 30.0, 6.0).tolist() == [0, 5, 10, 15, 20, 25, 30]
    assert sample_indices(5, 6.0, 6.0).tolist() == [0, 1, 2, 3, 4]
    assert sample_indices(3, 3.0, 6.0).tolist() == [0, 0, 1, 1, 2]
    assert sample_indices(1, 60.0, 6.0).tolist() == [0]
    with pytest.raises(ValueError, match="positive"):
        sample_indices(10, 0.0)
    with pytest.raises(ValueError, match="at least one"):
        sample_indices(0, 30.0)


def test_sample_frames_picks_those_frames():
    frames = moving_square(24)
    out = sample_frames(frames, src_fps=24.0, fps=6.0)
    assert np.array_equal(out, frames[[0, 4, 8, 12, 16, 20]])


def test_resize_square_tuple_and_short_side():
    frames = np.zeros((2, 48, 96, 3), np.uint8)
    frames[:, :, 48:] = 255
    assert resize_frames(frames, 32).shape == (2, 32, 32, 3)
    assert resize_frames(frames, (24, 40)).shape == (2, 24, 40, 3)
    half = resize_frames(frames, 24, short_side=True)
    assert half.shape == (2, 24, 48, 3)
    assert half[0, 0, 0, 0] == 0 and half[0, 0, -1, 0] == 255
    flow = np.ones((3, 20, 20, 2), np.float32)
    assert resize_frames(flow, 40).shape == (3, 40, 40, 2)
    assert resize_frames(frames, (48, 96)) is frames


def test_to_model_rgb_range():
    frames = np.array([[[[0, 255, 128]]]], np.uint8)
    out = to_model_rgb(frames)
    assert out.dtype == np.float32
    assert out[0, 0, 0].tolist() == pytest.approx([-1.0, 1.0, 128 / 127.5 - 1], abs=1e-6)
    with pytest.raises(ValueError, match="uint8"):
        to_model_rgb(frames.astype(np.float32))


def test_read_frames_from_jpegs(tmp_path):
    import cv2

    frames = moving_square(3, size=32)
    paths = []
    for i, frame in enumerate(frames, start=1):
        paths.append(tmp_path / f"frame_{i:010d}.jpg")
        cv2.imwrite(str(paths[-1]), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    out = read_frames(paths)
    assert out.shape == (3, 32, 32, 3) and out.dtype == np.uint8
    assert np.abs(out.astype(int) - frames).mean() < 4
    assert out[0, 16, 1, 0] > 150  # still RGB: the red border
    with pytest.raises(VideoError, match="frame_0000000009.jpg: file not found"):
        read_frames([tmp_path / "frame_0000000009.jpg"])
    (tmp_path / "bad.jpg").write_bytes(b"nope")
    with pytest.raises(VideoError, match=r"bad\.jpg: unreadable image"):
        read_frames([paths[0], tmp_path / "bad.jpg"])
    cv2.imwrite(str(tmp_path / "big.jpg"), np.zeros((40, 40, 3), np.uint8))
    with pytest.raises(VideoError, match=r"big\.jpg: size \(40, 40\) differs"):
        read_frames([paths[0], tmp_path / "big.jpg"])


# ----- any user video ---------------------------------------------------------------------------


def write_container(path, frames, fps, fourcc):
    """RGB frames into any container OpenCV writes (write_video itself writes .mp4 only)."""
    h, w = frames.shape[1:3]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (w, h))
    assert writer.isOpened(), path
    for f in frames:
        writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    writer.release()
    return path


def test_resample_keeps_the_frame_shown_at_each_instant():
    times = [0.0, 0.12, 0.16, 0.40, 0.44, 0.52, 0.92, 1.0]
    out = list(resample(zip(times, "abcdefgh", strict=True), fps=10.0))
    instants = [k / 10 for k in range(11)]
    assert [t for t, _ in out] == pytest.approx(instants)
    # Independently: the last frame whose time is at or before the instant.
    expected = ["abcdefgh"[bisect.bisect_right(times, t + 1e-9) - 1] for t in instants]
    assert [x for _, x in out] == expected
    # A timestamp rounded to the millisecond, just after the instant, is still that instant's.
    assert [x for _, x in resample([(0, "a"), (0.167, "b")], 6.0)] == ["a", "b"]
    late = [(0, "a"), (1 / 6 + 2 * TIME_TOLERANCE, "b")]  # later than rounding explains
    assert [x for _, x in resample(late, 6.0)] == ["a", "a"]
    with pytest.raises(VideoError, match="do not increase"):
        list(resample([(0, "a"), (0.1, "b"), (0.1, "c")], 6.0))


@pytest.mark.parametrize(("suffix", "fourcc"), [(".mp4", "mp4v"), (".avi", "MJPG"),
                                                (".webm", "VP80"), (".mov", "mp4v")])  # fmt: skip
def test_every_container_is_resampled_by_its_timestamps(tmp_path, suffix, fourcc):
    frames = moving_square(31, size=48, step=1)
    path = write_container(tmp_path / f"clip{suffix}", frames, 30.0, fourcc)
    clip = read_clip(path, fps=6.0)
    decoded, _ = read_video(path)
    assert clip.frames.shape == (7, 48, 48, 3) and clip.source_fps == pytest.approx(30.0)
    assert np.array_equal(clip.frames, decoded[::5])
    assert clip.times == pytest.approx(np.arange(7) / 6.0, abs=1e-3)
    small = read_clip(path, fps=6.0, size=24)
    assert small.frames.shape == (7, 24, 24, 3)


def test_a_folder_of_frames_needs_its_rate(tmp_path):
    frames = moving_square(13, size=32)
    for i, f in enumerate(frames):  # frame_2 before frame_10: natural order
        cv2.imwrite(str(tmp_path / f"frame_{i + 1}.png"), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    clip = read_clip(tmp_path, fps=6.0, source_fps=12.0)
    assert np.array_equal(clip.frames, frames[::2])
    with pytest.raises(VideoError, match="no frame rate; give it"):
        read_clip(tmp_path, fps=6.0)
    with pytest.raises(VideoError, match="no .jpg"):
        read_clip(tmp_path / "..", fps=6.0, source_fps=12.0)


def test_a_variable_rate_video_is_read_at_its_real_times(tmp_path):
    ffmpeg = pytest.importorskip("imageio_ffmpeg").get_ffmpeg_exe()
    durations = [0.12, 0.04, 0.24, 0.04, 0.08, 0.40, 0.08]  # multiples of ffmpeg's 40 ms tick
    lines = []
    for i, d in enumerate(durations):
        cv2.imwrite(str(tmp_path / f"f{i}.png"), np.full((32, 48, 3), 30 * i, np.uint8))
        lines += [f"file 'f{i}.png'", f"duration {d}"]
    lines.append(f"file 'f{len(durations) - 1}.png'")
    (tmp_path / "list.txt").write_text("\n".join(lines) + "\n")
    subprocess.run([ffmpeg, "-loglevel", "error", "-f", "concat", "-i", "list.txt", "-fps_mode",
                    "vfr", "-c:v", "mpeg4", "-q:v", "2", "-pix_fmt", "yuv420p", "vfr.mkv"],
                   cwd=tmp_path, check=True)  # fmt: skip
    clip = read_clip(tmp_path / "vfr.mkv", fps=10.0)
    starts = np.concatenate([[0.0], np.cumsum(durations)])
    instants = np.arange(11) / 10
    expected = [30 * min(bisect.bisect_right(starts, t + 1e-9) - 1, 6) for t in instants]
    assert np.rint(clip.frames.mean(axis=(1, 2, 3))).tolist() == pytest.approx(expected, abs=2)
    # Read as a constant-rate file (its nominal rate) the frames would be others.
    constant, nominal = read_video(tmp_path / "vfr.mkv")
    naive = constant[sample_indices(len(constant), nominal, 10.0)].mean(axis=(1, 2, 3))
    assert not np.allclose(naive[: len(expected)], expected[: len(naive)], atol=2)


def test_window_spans():
    assert window_spans(3.4, None) == [(0.0, 3.4)]
    assert window_spans(3.4, 4.0) == [(0.0, 3.4)]
    assert window_spans(10.0, 4.0) == [(0.0, 4.0), (4.0, 8.0), (6.0, 10.0)]
    assert window_spans(8.0, 4.0, 2.0) == [(0.0, 4.0), (2.0, 6.0), (4.0, 8.0)]
    with pytest.raises(ValueError, match="positive"):
        window_spans(10.0, 4.0, 0.0)


def test_a_wide_video_is_shrunk_and_the_centre_square_kept():
    from predictor.data import prepare_inputs

    wide = np.zeros((4, 90, 160, 3), np.uint8)
    wide[:, :, :30], wide[:, :, 30:130], wide[:, :, 130:] = 250, 120, 10  # the square: 35..125
    rgb = prepare_inputs(resize_frames(wide, 32, short_side=True), None, 4, 32, ("rgb",))["rgb"]
    assert rgb.shape == (3, 4, 32, 32)
    assert torch.allclose(rgb, torch.full_like(rgb, 120 / 127.5 - 1), atol=0.02)


# ----- a trained model on the same scripted demo at 6, 30 and 60 fps -----------------------------

DEMO = ("shake_prismatic", 101)
"""A seed the run never trained on (its clips use seeds drawn from the generator's stream)."""


def _predict_cli(*args):
    """``predictor predict ARGS`` in a fresh process: (status, stdout, stderr)."""
    r = subprocess.run([sys.executable, "-m", "predictor", "predict", *map(str, args)],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    return r.returncode, r.stdout, r.stderr


def _predict_here(capsys, *args):
    """``predictor predict ARGS`` through the CLI's main in this process (no start-up cost)."""
    from predictor.cli import main

    capsys.readouterr()
    status = main(["predict", *map(str, args)])
    out = capsys.readouterr()
    return status, out.out, out.err


@pytest.fixture(scope="module")
def demo_videos(tmp_path_factory):
    """The DEMO episode as a 6 fps mp4 (record_demo) and as 30 and 60 fps mp4s (the same
    physics rendered at more instants), with the raw frames of each."""
    from mcenv.demos import record_demo

    root = tmp_path_factory.mktemp("demo")
    task, seed = DEMO
    demo = record_demo(task, seed=seed, width=SIZE, height=SIZE, fps=6.0)
    raw = {6: demo.video}
    for fps in (30, 60):
        raw[fps], code = render_episode(task, seed, fps)
        assert code == str(demo.measured)  # the same episode, measured the same
    paths = {fps: write_video(root / f"demo_{fps}fps.mp4", f, fps) for fps, f in raw.items()}
    return raw, paths, demo


def test_high_rate_renders_are_the_same_episode(demo_videos):
    raw, _, _ = demo_videos
    # record_demo renders at 40 ms control steps: at 0, 1, 2, 3 s all three share an instant.
    for second in range(4):
        k6 = round(second * 6)
        assert np.array_equal(raw[30][30 * second], raw[60][60 * second])
        assert np.array_equal(raw[6][k6], raw[30][30 * second])


def test_30_and_60_fps_give_the_6_fps_code_and_inputs(two_task_run, demo_videos, capsys):
    import predictor

    raw, paths, demo = demo_videos
    model = predictor.load(two_task_run)
    # Resampling the raw renders to the model's 6 fps gives the very same tensors.
    raw30, raw60 = (model.inputs(raw[f], fps=f) for f in (30, 60))
    assert all(torch.equal(raw30[k], raw60[k]) for k in raw30)
    # From the mp4s: each file's frames at exactly k / 6 s, whatever its rate.
    for fps in (30, 60):
        clip = model.read(paths[fps])
        decoded, _ = read_video(paths[fps])
        assert np.array_equal(clip.frames, decoded[:: fps // 6])
    inputs = {f: model.inputs(model.read(p).frames, fps=6.0) for f, p in paths.items()}
    codes = {f: model.predict_video(p).code for f, p in paths.items()}
    assert codes[30] == codes[6] and codes[60] == codes[6]
    # The old behaviour (a 60 fps video read as if it were at 6 fps) gives flow far from that.
    dropped = model.inputs(read_video(paths[60])[0], fps=6.0)
    diff = {f: float((inputs[f]["flow"] - inputs[6]["flow"]).abs().mean()) for f in (30, 60)}
    wrong = float((dropped["flow"] - inputs[6]["flow"]).abs().mean())
    assert max(diff.values()) < wrong
    for fps, run_cli in ((30, _predict_here), (60, _predict_cli)):
        args = (paths[fps], "--checkpoint", two_task_run, "--json")
        status, stdout, stderr = run_cli(capsys, *args) if fps == 30 else run_cli(*args)
        assert status == 0, stderr[-2000:]
        out = json.loads(stdout)
        assert out["code"] == str(codes[6]) and out["source_fps"] == pytest.approx(fps)
        end = (len(demo.video) - 1) / 6  # the last instant k / 6 inside the episode
        assert len(out["windows"]) == 1 and out["end"] == pytest.approx(end, abs=1e-3)


def test_a_long_video_gets_one_code_per_window(two_task_run, demo_videos, tmp_path, capsys):
    import predictor

    model = predictor.load(two_task_run)
    raw, paths, _ = demo_videos
    drawer, _ = render_episode("open_drawer", 102, 30)
    # The drawer starts on an instant k / 6 s; windows of the shake's length, in source frames.
    shake = raw[30][: len(raw[30]) - 1 - (len(raw[30]) - 1) % 5]
    alone = {
        "shake": model.predict_video(write_video(tmp_path / "shake.mp4", shake, 30.0)),
        "drawer": model.predict_video(write_video(tmp_path / "drawer.mp4", drawer, 30.0)),
    }
    # A briefly trained model may give both the same code; its probabilities still tell them
    # apart, so each window is also matched to its clip alone by probabilities.
    assert _max_gap(alone["shake"].probabilities, alone["drawer"].probabilities) > 1e-3
    both = write_video(tmp_path / "both.mp4", np.concatenate([shake, drawer]), 30.0)
    args = (both, "--checkpoint", two_task_run, "--window", f"{len(shake)}f")
    status, stdout, stderr = _predict_here(capsys, *args)
    assert status == 0, stderr[-2000:]
    lines = stdout.strip().splitlines()
    assert len(lines) == 3 and lines[-1].startswith("(2 windows")
    first, second = (line.split()[:3] for line in lines[:2])
    seconds, total = len(shake) / 30, (len(shake) + len(drawer) - 1) / 30
    assert first == [f"0.00-{seconds:.2f}", "s", str(alone["shake"].code)]
    assert second == [f"{total - seconds:.2f}-{total:.2f}", "s", str(alone["drawer"].code)]
    status, stdout, stderr = _predict_here(capsys, *args, "--json")
    assert status == 0, stderr[-2000:]
    windows = json.loads(stdout)["windows"]
    # Each window is its own clip (up to the re-encoding of the joined video), not the other.
    for window, clip, other in zip(windows, alone, reversed(alone), strict=True):
        own = _max_gap(window["probabilities"], alone[clip].probabilities)
        assert own < _max_gap(window["probabilities"], alone[other].probabilities)


def _max_gap(a: dict[str, dict[str, float]], b: dict[str, dict[str, float]]) -> float:
    """The largest difference between two predictions' class probabilities."""
    return max(abs(a[c][k] - b[c][k]) for c in a for k in a[c])


def test_short_unreadable_and_frameless_clips_are_one_line_and_status_2(
    two_task_run, tmp_path, capsys
):
    short = write_video(tmp_path / "short.mp4", moving_square(4, size=32), 30.0)  # 0.1 s
    junk = tmp_path / "junk.webm"
    junk.write_bytes(b"not a video" * 30)
    (tmp_path / "frames").mkdir()
    cv2.imwrite(str(tmp_path / "frames" / "a.jpg"), np.zeros((8, 8, 3), np.uint8))
    cases = [
        (short, "too short, 0.10 s gives 1 frame(s) at 6 fps"),
        (junk, "junk.webm"),
        (tmp_path / "frames", "no frame rate"),
        (tmp_path / "none.mov", "no such file"),
    ]
    for video, needle in cases:
        status, _, stderr = _predict_here(capsys, video, "--checkpoint", two_task_run)
        assert status == 2, (video, stderr)
        assert stderr.count("\n") == 1 and needle in stderr, stderr
