"""``--animate``: figures/formation.gif (and .mp4 where ffmpeg is present), a bounded
number of frames of one size, read back with Pillow: the 2 s trails drawn, the map
filling the frame, the file's mode that of the other outputs."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from matplotlib.animation import FFMpegWriter
from matplotlib.colors import to_rgb
from PIL import Image

from cosim.cli import main
from cosim.outputs import animate
from cosim.outputs.run_folder import load_timeseries

WIDTH = round(animate.WIDTH_IN * animate.DPI)
#: a trail's pixels over the white background: TRAIL_COLOUR at TRAIL_ALPHA
TRAIL_RGB = 255 * (1 - animate.TRAIL_ALPHA) + animate.TRAIL_ALPHA * 255 * np.array(to_rgb(animate.TRAIL_COLOUR))


def frames_of(path: Path) -> list[np.ndarray]:
    """Every frame as RGB; all of one size, :data:`animate.WIDTH_IN` wide, an even height."""
    with Image.open(path) as im:
        width, height = im.size
        assert width == WIDTH and height % 2 == 0, im.size
        out = []
        for k in range(im.n_frames):
            im.seek(k)
            assert im.size == (width, height), (k, im.size)
            out.append(np.asarray(im.convert("RGB")).astype(np.int64))
        return out


def trail_pixels(frame: np.ndarray, tol: int = 14) -> int:
    """Pixels of a trail over the background (within ``tol`` of :data:`TRAIL_RGB`)."""
    return int((np.abs(frame - TRAIL_RGB).max(axis=2) <= tol).sum())


def blank_rows(frame: np.ndarray) -> tuple[int, int]:
    """How many rows at the top and at the bottom of ``frame`` are all background (its corner's colour)."""
    bg = (np.abs(frame - frame[0, 0]).max(axis=2) <= 3).all(axis=1)
    return int(np.argmax(~bg)), int(np.argmax(~bg[::-1]))


def moving(duration: float = 4.0, dt: float = 0.05, speed: float = 25.0) -> dict[str, np.ndarray]:
    """A time series of two agents 30 m apart moving along x at ``speed`` (m/s), no links."""
    t = np.arange(round(duration / dt) + 1) * dt
    pos = np.zeros((t.size, 2, 2))
    pos[:, :, 0] = speed * t[:, None]
    pos[:, 1, 1] = 30.0
    none_i, none_f = np.zeros(0, dtype=np.int64), np.zeros(0)
    return {"t": t, "positions": pos, "alive": np.ones((t.size, 2), dtype=bool), "link_sample": none_i,
            "link_i": none_i, "link_j": none_i, "r_hat": none_f, "spacing": none_f, "outage_est": none_f,
            "outage_true": none_f}


def test_frame_indices_are_bounded_and_span_the_run() -> None:
    assert animate.frame_indices(0).size == 0
    assert animate.frame_indices(50).tolist() == list(range(50))
    f = animate.frame_indices(3001, 200)
    assert f.size == 200 and f[0] == 0 and f[-1] == 3000 and np.all(np.diff(f) > 0)
    assert np.diff(f).max() - np.diff(f).min() <= 1  # evenly spread


def test_run_animate_writes_the_gif(viz_run: Path) -> None:
    """``cosim run --animate`` of a 1 s run (101 samples): 101 frames 480 pixels wide that
    change over the run (the agents move and the time stamp runs)."""
    frames = frames_of(viz_run / "figures" / "formation.gif")
    assert len(frames) == 101
    first, last = frames[0], frames[-1]
    assert first.std() > 10 and last.std() > 10  # not blank
    assert (first != last).any(axis=2).mean() > 0.001
    assert (viz_run / "figures" / "formation.mp4").exists() == FFMpegWriter.isAvailable()


def test_export_animate_subsamples_a_long_run(viz_run: Path, tmp_path: Path) -> None:
    """The frames are subsampled to ``max_frames`` (40 of 101 samples here); ``cosim export
    RUN --animate`` redraws the movie of a run folder (101 frames, under the default bound)."""
    d = tmp_path / "long"
    shutil.copytree(viz_run, d)
    (d / "figures" / "formation.gif").unlink()
    ts = load_timeseries(d / "timeseries.npz")
    written = animate.write(ts, d / "figures", max_frames=40, mp4=False)
    assert written == [d / "figures" / "formation.gif"] and len(frames_of(written[0])) == 40
    (d / "figures" / "formation.gif").unlink()
    assert main(["export", str(d), "--animate", "--quiet"]) == 0
    assert len(frames_of(d / "figures" / "formation.gif")) == 101
    assert not [p.name for p in (d / "figures").iterdir() if p.name.startswith(".")]  # atomic: no temp left


def test_the_gif_has_the_mode_of_the_other_outputs(viz_run: Path) -> None:
    """0666 less the umask, like formation.png and summary.json (not mkstemp's 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    modes = {p.name: p.stat().st_mode & 0o777 for p in (viz_run / "summary.json", viz_run / "figures" / "formation.png",
                                                         viz_run / "figures" / "formation.gif")}
    assert set(modes.values()) == {0o666 & ~umask}, {k: oct(v) for k, v in modes.items()}


def test_trails_are_drawn_and_last_two_seconds(tmp_path: Path) -> None:
    """Two agents moving at a constant speed: no trail at t = 0, a trail twice as long at
    t = 2 s as at 1 s, and no longer at 3 and 4 s than at 2 s (it covers the last 2 s)."""
    gif = animate.write(moving(), tmp_path, mp4=False)[0]
    frames = frames_of(gif)
    assert len(frames) == 81  # every sample, 0.05 s apart
    n = {t: trail_pixels(frames[round(t / 0.05)]) for t in (0.0, 1.0, 2.0, 3.0, 4.0)}
    assert n[0.0] < 20 and n[1.0] > 500, n
    assert 1.6 < n[2.0] / n[1.0] < 2.4, n
    assert 0.85 < n[3.0] / n[2.0] < 1.15 and 0.85 < n[4.0] / n[2.0] < 1.15, n


def test_trails_show_in_a_run(viz_run: Path) -> None:
    """In the paper's scenario, where agents move along their links, the trails show at the
    end of the 1 s run and not in its first frame."""
    frames = frames_of(viz_run / "figures" / "formation.gif")
    assert trail_pixels(frames[0]) < 20 and trail_pixels(frames[-1]) > 60


def test_the_map_fills_the_frame(viz_run: Path) -> None:
    """No blank band above or below the map: at most 6 % of the rows at the top (the title's
    margin) and at the bottom (below the x label) are all background."""
    for frame in frames_of(viz_run / "figures" / "formation.gif")[::25]:
        top, bottom = blank_rows(frame)
        assert top <= 0.06 * frame.shape[0] and bottom <= 0.06 * frame.shape[0], (top, bottom, frame.shape)


@pytest.mark.skipif(not FFMpegWriter.isAvailable(), reason="ffmpeg is not installed")
def test_mp4_where_ffmpeg_is(viz_run: Path) -> None:
    mp4 = viz_run / "figures" / "formation.mp4"
    assert mp4.stat().st_size > 1000 and mp4.read_bytes()[4:8] == b"ftyp"


def test_a_team_in_space_is_animated_from_above(space_run: Path, tmp_path: Path) -> None:
    """``cosim run --animate`` of a team in space: the formation from above, as formation.png
    draws it (101 frames); ``cosim export RUN --animate`` draws the same frames."""
    frames = frames_of(space_run / "figures" / "formation.gif")
    assert len(frames) == 101 and frames[0].std() > 10
    assert (frames[0] != frames[-1]).any(axis=2).mean() > 0.001
    d = tmp_path / "copy"
    shutil.copytree(space_run, d)
    (d / "figures" / "formation.gif").unlink()
    assert main(["export", str(d), "--animate", "--quiet"]) == 0
    again = frames_of(d / "figures" / "formation.gif")
    assert all(np.array_equal(a, b) for a, b in zip(frames, again, strict=True))
