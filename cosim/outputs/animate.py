"""``figures/formation.gif`` (and ``formation.mp4`` where ffmpeg is present): the formation
as a movie, drawn from the time series alone with matplotlib's animation writers.

Each frame shows the agents (grey once crashed), their trails over the last ``trail_s``
seconds (wide translucent bands of :data:`TRAIL_COLOUR` under the links, so both show
where agents move along a link), every link i -> j
as the half segment from i to the midpoint coloured by i's estimated outage (the colours
of :mod:`cosim.outputs.foxglove`), and the simulated time. A frame is :data:`WIDTH_IN`
wide; its height follows the formation's extent over the whole run, so the map fills it.
A team in space is seen from above (x, y), as ``formation.png`` draws it. At most ``max_frames`` frames, evenly subsampled, so a 30 s run animates in seconds.
Written atomically (:func:`cosim.outputs.io.atomic_path`), like every output.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.outputs.io import atomic_path

MAX_FRAMES = 200
FPS = 20
DPI = 80
WIDTH_IN = 6.0  #: frame width, inches (480 pixels at :data:`DPI`)
#: margins around the map, inches: left (y labels), right (the colour bar), bottom (x labels), top (title)
MARGIN_IN = (0.7, 1.05, 0.5, 0.35)
MAP_HEIGHT_IN = (2.0, 6.0)  #: the map's height is kept within these bounds, inches
TRAIL_COLOUR = "tab:purple"  #: the trails' colour, drawn with opacity :data:`TRAIL_ALPHA`
TRAIL_ALPHA = 0.4
TRAIL_WIDTH = 6.0  #: points: three times a link's width


def frame_indices(n_samples: int, max_frames: int = MAX_FRAMES) -> npt.NDArray[np.int64]:
    """Sample indices of the frames: all if at most ``max_frames``, else ``max_frames``
    evenly spread from the first sample to the last."""
    if n_samples <= 0:
        return np.zeros(0, dtype=np.int64)
    k = min(n_samples, max(2, max_frames))
    return np.unique(np.linspace(0, n_samples - 1, k).round().astype(np.int64))


def _gif_writer(fps: int) -> Any:
    """matplotlib's PillowWriter, each frame reduced to 256 colours as it is grabbed with
    Pillow's fast octree quantizer, undithered (the default median cut at save time costs
    several times the drawing, and dithering makes the file larger)."""
    from matplotlib.animation import PillowWriter
    from PIL import Image

    class FastGif(PillowWriter):
        def grab_frame(self, **savefig_kwargs: Any) -> None:
            super().grab_frame(**savefig_kwargs)
            frames = getattr(self, "_frames")  # PillowWriter's grabbed frames, saved by finish()  # noqa: B009
            frames[-1] = frames[-1].convert("RGB").quantize(256, method=Image.Quantize.FASTOCTREE,
                                                            dither=Image.Dither.NONE)

    return FastGif(fps=fps)


def write(ts: Mapping[str, npt.NDArray[Any]], folder: str | Path, *, max_frames: int = MAX_FRAMES,
          fps: int = FPS, trail_s: float = 2.0, mp4: bool | None = None) -> list[Path]:
    """Write ``folder/formation.gif`` and, if ``mp4`` (default: where ffmpeg is present),
    ``folder/formation.mp4``; the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from cosim.outputs.foxglove import outage_colours, samples_of

    d = Path(folder)
    samples = list(samples_of(ts))
    frames = frame_indices(len(samples), max_frames)
    if frames.size == 0:
        return []
    above = ts["positions"].shape[2] == 3  # a team in space, seen from above
    pos = np.asarray(ts["positions"][..., :2], dtype=np.float64)
    t = np.asarray(ts["t"], dtype=np.float64)
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    trail = max(1, round(trail_s / dt))
    fig, ax = _figure(pos, "Formation from above" if above else "Formation")
    links = LineCollection([], linewidths=2.0, zorder=1)
    ax.add_collection(links)
    trails = [ax.plot([], [], color=TRAIL_COLOUR, alpha=TRAIL_ALPHA, lw=TRAIL_WIDTH, zorder=0.5,
                      solid_capstyle="round")[0] for _ in range(pos.shape[1])]
    dots = ax.scatter(pos[0, :, 0], pos[0, :, 1], s=30, color="tab:blue", zorder=3)
    stamp = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9, family="monospace")

    def draw(k: int) -> None:
        s = samples[k]
        xy = s.positions[:, :2]
        for a, line in enumerate(trails):
            seg = pos[max(0, k - trail):k + 1, a]
            line.set_data(seg[:, 0], seg[:, 1])
        ok = np.asarray(np.isfinite(xy).all(axis=1), dtype=np.bool_)
        dots.set_offsets(np.where(ok[:, None], xy, np.nan))
        dots.set_color(np.where(s.alive[:, None], matplotlib.colors.to_rgba_array("tab:blue"),
                                matplotlib.colors.to_rgba_array("0.6")).tolist())
        li, lj = s.links[:, 0].astype(np.int64), s.links[:, 1].astype(np.int64)
        m = ok[li] & ok[lj]
        start, mid = xy[li[m]], (xy[li[m]] + xy[lj[m]]) / 2
        links.set_segments(list(np.stack([start, mid], axis=1)))
        links.set_color(outage_colours(s.links[m, 4]).tolist())
        stamp.set_text(f"t = {s.t:6.2f} s   links {int(m.sum())}")

    writers = _writers(d, fps, mp4)
    try:
        with contextlib.ExitStack() as stack:
            for w, target in writers:
                stack.enter_context(w.saving(fig, str(stack.enter_context(atomic_path(target))), DPI))
            for k in frames.tolist():
                draw(k)
                for w, _ in writers:
                    w.grab_frame()
    finally:
        plt.close(fig)
    return [p for _, p in writers]


def _layout(pos: npt.NDArray[np.float64]) -> tuple[tuple[float, float], npt.NDArray[np.float64],
                                                   npt.NDArray[np.float64]]:
    """The frame's size (inches) and the map's lower and upper corners (m) for positions
    ``pos`` (samples x agents x 2, m). The frame is :data:`WIDTH_IN` wide and as high as
    the map needs to show every finite position (with an 8 % pad) at equal scale, within
    :data:`MAP_HEIGHT_IN`, in a whole even number of pixels (for H.264); the limits are
    widened about their centre to the map's shape, so the map fills its place."""
    finite = pos[np.isfinite(pos).all(axis=2)]
    lo, hi = (finite.min(axis=0), finite.max(axis=0)) if finite.size else (np.zeros(2), np.ones(2))
    pad = 0.08 * max(float((hi - lo).max()), 1.0)
    lo, hi = lo - pad, hi + pad
    left, right, bottom, top = MARGIN_IN
    map_w = WIDTH_IN - left - right
    span = hi - lo
    map_h = min(max(map_w * float(span[1] / span[0]), MAP_HEIGHT_IN[0]), MAP_HEIGHT_IN[1])
    height = 2 * math.ceil((map_h + bottom + top) * DPI / 2) / DPI
    map_h = height - bottom - top
    scale = max(float(span[0]) / map_w, float(span[1]) / map_h)  # m per inch
    half = np.array([map_w, map_h]) * scale / 2
    mid = (lo + hi) / 2
    return (WIDTH_IN, height), mid - half, mid + half


def _figure(pos: npt.NDArray[np.float64], title: str = "Formation") -> tuple[Any, Any]:
    """The figure and axes of the animation (:func:`_layout`), placed by hand (no layout
    engine: one draw a frame): labels, the map (``title``), the outage colour bar beside it."""
    import matplotlib
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    from cosim.outputs.foxglove import OUTAGE_CMAP, OUTAGE_VMAX

    (w, h), lo, hi = _layout(pos)
    left, right, bottom, top = MARGIN_IN
    map_w, map_h = w - left - right, h - bottom - top
    fig = plt.figure(figsize=(w, h), dpi=DPI)
    ax = fig.add_axes((left / w, bottom / h, map_w / w, map_h / h))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{title}, links coloured by estimated outage", fontsize=10)
    cax = fig.add_axes(((left + map_w + 0.15) / w, (bottom + 0.1 * map_h) / h, 0.15 / w, 0.8 * map_h / h))
    sm = matplotlib.cm.ScalarMappable(norm=Normalize(0, OUTAGE_VMAX), cmap=OUTAGE_CMAP)
    fig.colorbar(sm, cax=cax, label="estimated outage")
    return fig, ax


def _writers(d: Path, fps: int, mp4: bool | None) -> list[tuple[Any, Path]]:
    """The GIF writer, and the MP4 one if ``mp4`` (None: where ffmpeg is present), with their files."""
    from matplotlib import animation

    writers: list[tuple[Any, Path]] = [(_gif_writer(fps), d / "formation.gif")]
    if mp4 if mp4 is not None else animation.FFMpegWriter.isAvailable():
        writers.append((animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"]),
                        d / "formation.mp4"))
    return writers
