"""The self-contained HTML report: structure, no external resources, headless Chromium render."""

from __future__ import annotations

import base64
import io
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from crowdscan.viz import plots
from crowdscan.viz.report import ReportFigure, render_report, write_report

CHROMIUM = next((p for p in ("/usr/bin/chromium", shutil.which("chromium") or "",
                             shutil.which("chromium-browser") or "") if p and Path(p).exists()),
                None)


class _Collect(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.imgs: list[str] = []
        self.ids: list[str] = []
        self.cells: list[str] = []
        self.links: list[str] = []
        self._in_td = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if a.get("id"):
            self.ids.append(str(a["id"]))
        if tag == "img":
            self.imgs.append(str(a.get("src")))
        if tag in ("link", "script", "iframe"):
            self.links.append(tag)
        self._in_td = tag == "td"

    def handle_data(self, data: str) -> None:
        if self._in_td:
            self.cells.append(data)

    def handle_endtag(self, tag: str) -> None:
        self._in_td = False


def _report(tmp: Path) -> Path:
    figs = [ReportFigure.from_figure("timings", "Timings", "cost per stage",
                                     plots.plot_timings({"detector": 1.5, "tracker": 0.4})),
            ReportFigure.from_figure("counts", "Counts", "true vs estimated",
                                     plots.plot_count_comparison(np.arange(5), np.full(5, 3),
                                                                 np.full(5, 2)))]
    gif = io.BytesIO()
    Image.new("RGB", (20, 20), "red").save(gif, format="GIF")
    out = tmp / "report.html"
    write_report(out, title="crowdscan demo <hall>", summary="3 people & 5 frames",
                 metrics={"MOTA": 0.8125, "IDF1": 0.9, "ID switches": 2},
                 figures=figs, animation=gif.getvalue(),
                 timings={"background": 0.12, "detector": 1.5},
                 config_toml='[tracker]\nmode = "legs"\n',
                 details={"preset": "hall", "frames": 5})
    return out


def test_report_is_self_contained(tmp_path: Path) -> None:
    out = _report(tmp_path)
    text = out.read_text(encoding="utf-8")
    p = _Collect()
    p.feed(text)
    assert len(p.imgs) == 3
    assert all(src.startswith("data:image/") for src in p.imgs)
    # the embedded images decode
    for src in p.imgs:
        data = base64.b64decode(src.split(",", 1)[1])
        assert Image.open(io.BytesIO(data)).size[0] > 10
    assert p.links == []  # no scripts, no stylesheets, no frames
    assert not re.search(r"(src|href)=\"https?:", text)
    for key in ("metrics", "timings", "config", "run", "fig-timings", "fig-counts",
                "fig-animation"):
        assert key in p.ids
    assert "0.8125" in p.cells and "2" in p.cells and "1.5" in p.cells
    # escaped, not injected
    assert "crowdscan demo &lt;hall&gt;" in text and "3 people &amp; 5 frames" in text
    assert "mode = &quot;legs&quot;" in text


def test_render_report_minimal() -> None:
    text = render_report(title="t", summary="s", metrics={"MOTA": float("nan")})
    assert '<table id="metrics">' in text and "—" in text and "<img" not in text


def _chromium(args: list[str], tmp: Path) -> subprocess.CompletedProcess[str]:
    assert CHROMIUM is not None
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", "--disable-dev-shm-usage", f"--user-data-dir={tmp / 'profile'}",
           *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=90, check=False)


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian: "
                    "apt-get install -y chromium); the headless render check needs it")
def test_report_renders_in_headless_chromium(tmp_path: Path) -> None:
    out = _report(tmp_path)
    # a copy that records, after load, how many images the browser actually decoded
    probe = tmp_path / "probe.html"
    probe.write_text(out.read_text(encoding="utf-8").replace(
        "</body>", "<script>window.addEventListener('load', () => {"
        "document.body.setAttribute('data-decoded', Array.from(document.images)"
        ".filter(i => i.complete && i.naturalWidth > 0).length);"
        "document.body.setAttribute('data-rows', document.querySelectorAll("
        "'#metrics tbody tr').length);});</script></body>"), encoding="utf-8")
    dom = _chromium(["--virtual-time-budget=10000", "--dump-dom", probe.as_uri()], tmp_path)
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert 'data-decoded="3"' in dom.stdout
    assert 'data-rows="3"' in dom.stdout
    assert '<table id="metrics">' in dom.stdout and "MOTA" in dom.stdout
    shot = tmp_path / "shot.png"
    res = _chromium([f"--screenshot={shot}", "--window-size=1280,2000", out.as_uri()], tmp_path)
    assert res.returncode == 0 and shot.is_file(), res.stderr[-2000:]
    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    assert img.shape[:2] == (2000, 1280)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50  # text and figures, not a blank page


def test_report_columns_per_run() -> None:
    text = render_report(title="t", summary="s", columns=("hall (legs)", "lab (bodies)"),
                         metrics={"MOTA": [0.5, 0.9], "detection ratio": [0.93, None]},
                         timings={"track": [1.25, 0.5]}, details={"frames": [1200, 375]})
    assert "<th>metric</th><th>hall (legs)</th><th>lab (bodies)</th>" in text
    assert ('<tr><td>MOTA</td><td class="num">0.5</td><td class="num">0.9</td></tr>'
            in text)
    assert '<tr><td>detection ratio</td><td class="num">0.93</td><td></td></tr>' in text
    assert '<td class="num">1200</td><td class="num">375</td>' in text
