"""The environment's picture of the formation at the paused tick: agents (grey once
crashed), every link i -> j as the half segment from i to the midpoint coloured by i's
estimated outage (the colours of :mod:`cosim.outputs.foxglove` and of
``figures/formation.gif``), the time and the team's J.

* ``rgb_array``: a frame drawn on matplotlib's Agg canvas (no window, no pyplot);
* ``human``: the same figure in a pyplot window, redrawn and shown for ``1 / render_fps``
  s at each step, where matplotlib's backend is an interactive one (:func:`display`);
  without one (no display: matplotlib picks Agg) it is drawn off screen, at once.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.env.observe import EnvState

SIZE_IN = (6.0, 5.0)  #: inches
DPI = 80  #: so a frame is 480 x 400 pixels


def display() -> tuple[str, bool]:
    """matplotlib's backend and whether it can show a window (an interactive backend; not
    Agg or another file backend, what matplotlib picks where there is no display)."""
    import matplotlib
    from matplotlib.backends import BackendFilter, backend_registry

    name = str(matplotlib.get_backend())  # resolves matplotlib's automatic choice
    return name, name.lower() not in backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE)


class Renderer:
    """One figure, redrawn for every frame; with ``window``, a pyplot figure shown on screen."""

    def __init__(self, window: bool = False) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.figure import Figure

        self.window = window
        if window:
            import matplotlib.pyplot as plt

            self.fig = plt.figure(figsize=SIZE_IN, dpi=DPI)
            if self.fig.canvas.manager is not None:
                self.fig.canvas.manager.set_window_title("cosim.env")
            self.fig.show()  # without blocking
        else:
            self.fig = Figure(figsize=SIZE_IN, dpi=DPI)
            FigureCanvasAgg(self.fig)
        self.canvas = self.fig.canvas
        self.ax = self.fig.add_subplot()
        self.ax.set_aspect("equal", adjustable="box")
        self.ax.set_xlabel("x (m)")
        self.ax.set_ylabel("y (m)")
        self.links = LineCollection([], linewidths=2.0)
        self.ax.add_collection(self.links)
        self.dots = self.ax.scatter([], [], s=30, zorder=3)
        self.stamp = self.ax.text(0.02, 0.97, "", transform=self.ax.transAxes, va="top", fontsize=9,
                                  family="monospace")
        self.fig.subplots_adjust(left=0.14, right=0.97, bottom=0.11, top=0.95)

    def frame(self, s: EnvState) -> npt.NDArray[np.uint8]:
        """(H, W, 3) uint8: the formation of ``s`` (an off-screen renderer's)."""
        self._draw(s)
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()  # type: ignore[attr-defined]

    def show(self, s: EnvState, fps: float) -> None:
        """Draw the formation of ``s``; in a window, show it for ``1 / fps`` s (its GUI events
        handled; once the user has closed the window, nothing)."""
        if self.window:
            import matplotlib.pyplot as plt

            if not plt.fignum_exists(self.fig.number):
                return
            self._draw(s)
            self.canvas.draw_idle()
            self.canvas.start_event_loop(1.0 / fps)
        else:
            self._draw(s)
            self.canvas.draw()

    def close(self) -> None:
        """Close the window, if any."""
        if self.window:
            import matplotlib.pyplot as plt

            plt.close(self.fig)

    def _draw(self, s: EnvState) -> None:
        from matplotlib.colors import to_rgba_array

        from cosim.outputs.foxglove import outage_colours

        xy = s.positions
        ok = np.asarray(np.isfinite(xy).all(axis=1), dtype=np.bool_)
        self.dots.set_offsets(np.where(ok[:, None], xy, np.nan))
        self.dots.set_color(np.where(s.alive[:, None], to_rgba_array("tab:blue"), to_rgba_array("0.6")).tolist())
        li, lj = s.links[:, 0].astype(np.int64), s.links[:, 1].astype(np.int64)
        m = ok[li] & ok[lj]
        start, mid = xy[li[m]], (xy[li[m]] + xy[lj[m]]) / 2
        self.links.set_segments(list(np.stack([start, mid], axis=1)))
        self.links.set_color(outage_colours(s.links[m, 4]).tolist())
        self._limits(xy[ok])
        self.stamp.set_text(f"t = {s.t:7.3f} s   links {int(m.sum())}   J {s.team_j:.3g}")

    def _limits(self, xy: npt.NDArray[Any]) -> None:
        lo, hi = (xy.min(axis=0), xy.max(axis=0)) if xy.size else (np.zeros(2), np.ones(2))
        pad = 0.08 * max(float((hi - lo).max()), 1.0)
        self.ax.set_xlim(lo[0] - pad, hi[0] + pad)
        self.ax.set_ylim(lo[1] - pad, hi[1] + pad)
