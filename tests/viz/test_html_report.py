"""``cosim report DIR --html``: one self-contained report.html for a run folder and for a
sweep folder, rendered in headless Chromium (skipped where Chromium cannot be had)."""

from __future__ import annotations

import base64
import io
import json
import os
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from cosim.cli import main

pytest.importorskip("jinja2", reason="needs the viz extra (jinja2): pip install -e '.[viz]'")

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed "
                                    "(Debian: apt-get install chromium; .ci/run installs it)")


class Page(HTMLParser):
    """What the tests look at in a page: the title, the tables' rows by section, the images,
    the figure captions."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.title = ""
        self.rows: dict[str, int] = {}
        self.images: list[str] = []
        self.links: list[str] = []
        self.captions: list[str] = []
        self._section = ""
        self._in_title = False
        self._in_caption = False
        self.feed(text)

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "title":
            self._in_title = True
        elif tag == "section":
            self._section = a.get("id") or ""
        elif tag == "tr":
            self.rows[self._section] = self.rows.get(self._section, 0) + 1
        elif tag == "img":
            self.images.append(a.get("src") or "")
        elif tag in ("link", "script") and (a.get("href") or a.get("src")):
            self.links.append(a.get("href") or a.get("src") or "")
        elif tag == "figcaption":
            self._in_caption = True
            self.captions.append("")

    def handle_endtag(self, tag: str) -> None:
        self._in_title = self._in_title and tag != "title"
        self._in_caption = self._in_caption and tag != "figcaption"

    def handle_data(self, data: str) -> None:
        if self._in_title:
            self.title += data
        if self._in_caption:
            self.captions[-1] += data


def chromium(page: Path, tmp: Path, size: tuple[int, int] = (1280, 1400)) -> tuple[str, np.ndarray]:
    """The DOM Chromium built of ``page`` and a screenshot of its first ``size`` pixels."""
    assert CHROMIUM is not None
    flags = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp / 'profile'}",
             f"--window-size={size[0]},{size[1]}"]
    url = page.resolve().as_uri()
    dom = subprocess.run([*flags, "--dump-dom", url], capture_output=True, text=True, timeout=120, check=True).stdout
    shot = tmp / "shot.png"
    subprocess.run([*flags, f"--screenshot={shot}", url], capture_output=True, timeout=120, check=True)
    with Image.open(shot) as im:
        return dom, np.asarray(im.convert("RGB")).astype(np.int64)


def layout(page: Path, tmp: Path, expr: str, width: int = 1280) -> object:
    """The value of JavaScript ``expr`` once Chromium has laid ``page`` out (and loaded its
    images) in a window ``width`` pixels wide: a copy of the page that puts its JSON in the
    title, read back from the DOM."""
    assert CHROMIUM is not None
    probe = tmp / f"probe-{page.name}"
    script = f"<script>addEventListener('load', () => {{ document.title = JSON.stringify({expr}); }});</script>"
    probe.write_text(page.read_text().replace("</body>", script + "</body>"))
    flags = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run",
             f"--user-data-dir={tmp / 'profile-layout'}", f"--window-size={width},1000"]
    dom = subprocess.run([*flags, "--dump-dom", probe.resolve().as_uri()], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    return json.loads(Page(dom).title)


#: the figures' horizontal extent in the figures section, and each image's shown and natural width (px)
FIGURES_LAYOUT = """(() => {
  const figs = document.querySelector('#figures .figs'), imgs = [...figs.querySelectorAll('img')];
  const r = imgs.map(i => i.getBoundingClientRect());
  return {figs: figs.clientWidth, span: Math.max(...r.map(b => b.right)) - Math.min(...r.map(b => b.left)),
          imgs: imgs.map((i, k) => ({alt: i.alt, shown: r[k].width, natural: i.naturalWidth}))};
})()"""

#: the page's and the aggregate table's widths against the window's and their card's (px)
TABLE_LAYOUT = """(() => {
  const t = document.querySelector('#aggregate table'), box = t.parentElement;
  const card = document.querySelector('#aggregate').getBoundingClientRect();
  return {page: document.documentElement.scrollWidth, window: innerWidth, table: t.scrollWidth,
          box: box.clientWidth, box_scroll: box.scrollWidth, overflow: getComputedStyle(box).overflowX,
          box_right: box.getBoundingClientRect().right, card_right: card.right};
})()"""


def near(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 12) -> int:
    """Pixels within ``tol`` of colour ``rgb``."""
    return int((np.abs(img - np.array(rgb)).max(axis=2) <= tol).sum())


def check_page(html: Path, title: str, figures: int) -> Page:
    page = Page(html.read_text())
    assert page.title == title
    assert page.links == []  # self-contained: nothing to fetch
    assert len(page.images) == figures
    for src in page.images:
        assert src.startswith("data:image/png;base64,")
        with Image.open(io.BytesIO(base64.b64decode(src.split(",", 1)[1]))) as im:
            assert im.format == "PNG" and min(im.size) > 100
    return page


def test_run_report(viz_run: Path, tmp_path: Path) -> None:
    assert main(["report", str(viz_run), "--html"]) == 0
    html = viz_run / "report.html"
    page = check_page(html, f"cosim run {viz_run.name}", figures=3)
    assert page.rows["summary"] > 25 and page.rows["packets"] >= 6 and page.rows["faults"] >= 4
    text = html.read_text()
    assert "the balance holds" in text and "restart" in text
    if CHROMIUM is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium): rendering not checked")
    dom, shot = chromium(html, tmp_path)
    rendered = Page(dom)
    assert rendered.title == page.title and rendered.rows == page.rows and rendered.images == page.images
    assert shot.shape == (1400, 1280, 3)
    assert shot.std() > 20  # not blank
    assert near(shot, (0x1F, 0x3B, 0x57)) > 20_000  # the header bar
    assert near(shot, (31, 119, 180), tol=20) > 500  # the figures' lines (matplotlib's tab:blue): images drawn


def test_the_report_of_a_team_in_space(space_run: Path, tmp_path: Path) -> None:
    """The report of a run in space shows its four figures, space.png among them, with their
    captions; rendered by Chromium (screenshot kept beside the page)."""
    from cosim.outputs.figures import CAPTIONS

    assert main(["report", str(space_run), "--html"]) == 0
    html = space_run / "report.html"
    page = check_page(html, f"cosim run {space_run.name}", figures=4)
    assert sorted(page.captions) == sorted(CAPTIONS[k] for k in ("formation", "estimates", "outage", "space"))
    if CHROMIUM is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium): rendering not checked")
    dom, shot = chromium(html, tmp_path, size=(1280, 2400))
    assert Page(dom).images == page.images
    assert shot.std() > 20 and near(shot, (31, 119, 180), tol=20) > 500
    Image.fromarray(shot.astype(np.uint8)).save(space_run / "report-shot.png")

def test_run_report_figures_fill_their_card_with_captions(viz_run: Path, tmp_path: Path) -> None:
    """The figures span their card's width at 1280 pixels, none shown smaller than it was
    drawn (so the formation's legend, 9 pt at 110 dpi, reads at 13 pixels or more); each
    has a caption saying what it shows, not its file name."""
    from cosim.outputs.figures import CAPTIONS

    assert main(["report", str(viz_run), "--html"]) == 0
    html = viz_run / "report.html"
    assert Page(html.read_text()).captions == [CAPTIONS["formation"], CAPTIONS["estimates"], CAPTIONS["outage"]]
    if CHROMIUM is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium): layout not checked")
    got = layout(html, tmp_path, FIGURES_LAYOUT)
    assert isinstance(got, dict)
    assert got["span"] >= 0.9 * got["figs"], got
    for img in got["imgs"]:
        assert img["shown"] >= 0.95 * img["natural"], got


def test_the_formation_legend_is_readable_and_hides_no_agent(viz_run: Path, monkeypatch: pytest.MonkeyPatch,
                                                               tmp_path: Path) -> None:
    """formation.png's legend: 9 pt or more, below the map (not over the agents)."""
    from cosim.outputs import figures
    from cosim.outputs.run_folder import load_timeseries

    drawn: list[Any] = []  # the figure, kept (pyplot's close leaves it drawable)
    monkeypatch.setattr(figures, "save_figure", lambda fig, path: drawn.append(fig))
    figures.formation(load_timeseries(viz_run / "timeseries.npz"), tmp_path / "formation.png")
    (fig,) = drawn
    legend = fig.legends[0] if fig.legends else fig.axes[0].get_legend()
    assert min(t.get_fontsize() for t in legend.get_texts()) >= 9
    fig.canvas.draw()
    assert legend.get_window_extent().y1 <= fig.axes[0].get_window_extent().y0  # below the map


def _embedded(html: Path) -> list[bytes]:
    """The decoded bytes of every image embedded in the page."""
    return [base64.b64decode(src.split(",", 1)[1]) for src in Page(html.read_text()).images]


def test_report_embeds_no_file_from_outside_the_folder(viz_run: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """A symbolic link among the figures (to a file outside, to /etc/passwd, to a figure of the
    folder itself) is not followed, a file named .png that is not a PNG image is not embedded,
    nor a FIFO (not waited on): each is named in a warning, the real figures are embedded."""
    d = tmp_path / "run"
    shutil.copytree(viz_run, d)
    secret = tmp_path / "secret.txt"
    secret.write_bytes(b"SECRET-MARKER " * 50)
    fig = d / "figures"
    (fig / "zzz_leak.png").symlink_to(secret)
    (fig / "zzz_passwd.png").symlink_to("/etc/passwd")
    (fig / "zzz_inside.png").symlink_to(fig / "formation.png")
    (fig / "zzz_text.png").write_bytes(b"SECRET-MARKER not an image")
    os.mkfifo(fig / "zzz_fifo.png")
    assert main(["report", str(d), "--html"]) == 0
    err = capsys.readouterr().err
    images = _embedded(d / "report.html")
    assert len(images) == 3 and all(im.startswith(b"\x89PNG\r\n\x1a\n") for im in images)
    assert not any(b"SECRET-MARKER" in im or b"root:" in im for im in images)
    assert "SECRET-MARKER" not in (d / "report.html").read_text()
    warnings = [ln for ln in err.splitlines() if ln.startswith("cosim report: warning:")]
    for name, why in (("zzz_leak", "symbolic link"), ("zzz_passwd", "symbolic link"), ("zzz_inside", "symbolic link"),
                      ("zzz_text", "not a PNG image"), ("zzz_fifo", "not a regular file")):
        assert any(f"figures/{name}.png" in w and why in w for w in warnings), (name, err)


def test_report_follows_no_linked_figures_folder(viz_run: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """``figures`` itself a link to a folder elsewhere: nothing of it is embedded."""
    d = tmp_path / "run"
    shutil.copytree(viz_run, d, ignore=shutil.ignore_patterns("figures"))
    (d / "figures").symlink_to(viz_run / "figures")
    assert main(["report", str(d), "--html"]) == 0
    assert _embedded(d / "report.html") == []
    (line,) = [ln for ln in capsys.readouterr().err.splitlines() if "warning" in ln]
    assert line == (f"cosim report: warning: no figures embedded from {str(d / 'figures')!r}: it is a symbolic "
                    "link: not followed (a run folder's files are its own)"), line


def test_report_of_a_partial_snapshot(viz_run: Path, tmp_path: Path) -> None:
    """A deployment's partial snapshot (the coordinator killed: no j_source, seed only in the
    snapshot's keys) and hand-edited fault records missing their kind: the page shows dashes."""
    d = tmp_path / "partial"
    shutil.copytree(viz_run, d)
    s = json.loads((d / "summary.json").read_text())
    keep = {"seed", "complete", "sim_time_s", "transport", "wall_time_s", "n_agents"}
    partial = {k: v for k, v in s.items() if k in keep} | {"complete": False, "partial": True}
    partial["faults"] = {"injected": [{"start": 0.3}], "events": [{"t": 0.3}]}
    (d / "summary.json").write_text(json.dumps(partial))
    assert main(["report", str(d), "--html"]) == 0
    text = (d / "report.html").read_text()
    assert "J from – ·" in text and "INCOMPLETE" in text


def test_report_of_a_run_folder_needs_html(viz_run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(viz_run)]) == 2
    assert "is a run folder" in capsys.readouterr().err


def test_sweep_report(tmp_path: Path) -> None:
    """A sweep's page with the default measures (an aggregate wider than the page): the
    table scrolls inside its card and the page does not; the captions are sentences."""
    out = tmp_path / "sweep"
    assert main(["sweep", "--set", "sim.duration=0.2", "--grid", "control.mu=25,50", "--seeds", "1",
                 "--jobs", "1", "--out", str(out), "--quiet"]) == 0
    assert main(["report", str(out), "--html", "--quiet"]) == 0
    html = out / "report.html"
    n_figures = len(list((out / "figures").glob("*.png")))
    page = check_page(html, f"cosim sweep {out.name}", figures=n_figures)
    assert n_figures >= 1
    assert page.rows["aggregate"] == 3 and page.rows["packets"] == 3  # a header and two grid points / runs
    assert len(page.captions) == n_figures and not [c for c in page.captions if "__" in c]
    assert "spacing_median (m) against control.mu: mean and 95 % CI over seeds" in page.captions
    assert "A value without ± is the same for every seed" in html.read_text()  # one seed: no ± at all
    if CHROMIUM is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium): rendering not checked")
    dom, shot = chromium(html, tmp_path)
    assert Page(dom).rows == page.rows
    assert shot.std() > 20 and near(shot, (0x1F, 0x3B, 0x57)) > 20_000
    got = layout(html, tmp_path, TABLE_LAYOUT)
    assert isinstance(got, dict)
    assert got["table"] > got["box"], got  # the default measures make a wide table...
    assert got["overflow"] == "auto" and got["box_scroll"] > got["box"], got  # ...that scrolls in its box
    assert got["box_right"] <= got["card_right"] and got["page"] <= got["window"], got  # the page does not
