"""Video reading, writing, resampling and scaling, on small synthetic moving-square clips."""

import numpy as np
import pytest

from predictor.video import (
    VideoError,
    read_frames,
    read_video,
    resize_frames,
    sample_frames,
    sample_indices,
    to_model_rgb,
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
