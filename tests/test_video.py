"""Video and frame writing: a short MP4 reads back with the frame count, size and fps
asked; PNG frames are lossless and appear atomically. No Vulkan needed."""

import numpy as np
import pytest

from tcement.video import FrameWriter, pad_even, read_video_info, write_png


def frames(n, w, h):
    out = []
    for i in range(n):
        f = np.zeros((h, w, 3), np.uint8)
        f[..., 0] = 20 * i
        f[h // 4:h // 2, (i * 10) % w:(i * 10) % w + 40, :] = 255
        out.append(f)
    return out


def test_mp4_round_trip(tmp_path):
    with FrameWriter(tmp_path, fps=25, video_name="short.mp4") as fw:
        for f in frames(10, 320, 240):
            fw.add(f)
    info = read_video_info(tmp_path / "short.mp4")
    assert info["frames"] == 10
    assert (info["width"], info["height"]) == (320, 240)
    assert info["fps"] == pytest.approx(25.0)
    assert info["codec"] == "h264" and info["pix_fmt"].startswith("yuv420p")
    assert not (tmp_path / "short.mp4.partial").exists()
    pngs = sorted((tmp_path / "frames").iterdir())
    assert [p.name for p in pngs] == [f"frame_{i:05d}.png" for i in range(10)]
    import imageio.v3 as iio

    np.testing.assert_array_equal(iio.imread(pngs[3]), frames(10, 320, 240)[3])


def test_odd_sizes_are_padded_and_fps_is_kept(tmp_path):
    with FrameWriter(tmp_path, fps=12, video_name="odd", frames=False) as fw:
        for f in frames(4, 161, 99):
            fw.add(f)
    assert not (tmp_path / "frames").exists()
    info = read_video_info(tmp_path / "odd.mp4")
    assert (info["frames"], info["width"], info["height"]) == (4, 162, 100)
    assert info["fps"] == pytest.approx(12.0)
    assert pad_even(np.zeros((3, 5, 3), np.uint8)).shape == (4, 6, 3)


def test_frames_only_and_failures(tmp_path):
    fw = FrameWriter(tmp_path, video=False)
    fw.add(np.ones((20, 30, 3)) * 0.5)  # floats in [0, 1] are accepted
    with pytest.raises(ValueError, match="first frame"):
        fw.add(np.zeros((21, 30, 3), np.uint8))
    fw.close()
    assert [p.name for p in (tmp_path / "frames").iterdir()] == ["frame_00000.png"]
    assert not list(tmp_path.glob("*.mp4"))
    with pytest.raises(RuntimeError, match="closed"):
        fw.add(np.zeros((20, 30, 3), np.uint8))
    with pytest.raises(ValueError, match="fps"):
        FrameWriter(tmp_path, fps=0)
    # an exception inside the with block leaves no MP4 (and no .partial)
    with pytest.raises(KeyError):
        with FrameWriter(tmp_path / "x", video_name="bad.mp4", frames=False) as fw:
            fw.add(np.zeros((16, 16, 3), np.uint8))
            raise KeyError("boom")
    assert not list((tmp_path / "x").iterdir())


def test_write_png_is_atomic(tmp_path):
    p = write_png(tmp_path / "still.png", np.full((10, 12, 3), 200, np.uint8))
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [q.name for q in tmp_path.iterdir()] == ["still.png"]
