"""``--animate``: figures/formation.gif (and .mp4 where ffmpeg is present), a bounded
number of frames of fixed size, read back with Pillow."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from matplotlib.animation import FFMpegWriter
from PIL import Image

from cosim.cli import main
from cosim.outputs import animate
from cosim.outputs.run_folder import load_timeseries

SIZE = (round(animate.SIZE_IN[0] * animate.DPI), round(animate.SIZE_IN[1] * animate.DPI))


def frames_of(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        out = []
        for k in range(im.n_frames):
            im.seek(k)
            assert im.size == SIZE, (k, im.size)
            out.append(np.asarray(im.convert("RGB")))
        return out


def test_frame_indices_are_bounded_and_span_the_run() -> None:
    assert animate.frame_indices(0).size == 0
    assert animate.frame_indices(50).tolist() == list(range(50))
    f = animate.frame_indices(3001, 200)
    assert f.size == 200 and f[0] == 0 and f[-1] == 3000 and np.all(np.diff(f) > 0)
    assert np.diff(f).max() - np.diff(f).min() <= 1  # evenly spread


def test_run_animate_writes_the_gif(viz_run: Path) -> None:
    """``cosim run --animate`` of a 1 s run (101 samples): 101 frames of 480 x 400 pixels that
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


@pytest.mark.skipif(not FFMpegWriter.isAvailable(), reason="ffmpeg is not installed")
def test_mp4_where_ffmpeg_is(viz_run: Path) -> None:
    mp4 = viz_run / "figures" / "formation.mp4"
    assert mp4.stat().st_size > 1000 and mp4.read_bytes()[4:8] == b"ftyp"
