"""The bench report in a real headless browser (Chromium over the DevTools protocol): no
console errors, no horizontal overflow at 420 px (a phone) nor at 1,920 px, tables scroll in
their own box, the 3-D viewer draws (WebGL through SwiftShader) and answers its toggles;
screenshots are written next to the report. Skips, saying so, where no browser is installed
(``bash scripts/bootstrap.sh test`` installs Debian's ``chromium`` when run as root)."""

from __future__ import annotations

from pathlib import Path

import pytest

from scdata.adapters.registry import load_adapter
from scdata.report.html import write_report
from scdata.runs.bench import BenchConfig, run_bench
from scdata.shard import write_shard
from scdata.splits.assign import SplitConfig
from scdata.splits.writer import make_splits
from tests.report.cdp import browser_page, find_browser
from tests.splits.conftest import make_content

BROWSER = find_browser()
pytestmark = pytest.mark.skipif(
    BROWSER is None,
    reason="no Chromium-family browser found (install Debian's chromium, e.g. by running "
    "`bash scripts/bootstrap.sh test` as root, or set SCDATA_BROWSER)",
)

_OVERFLOW = "[document.documentElement.scrollWidth, window.innerWidth]"
_VIEWER = """(() => { const p = document.getElementById('scv-plot');
  const gl = p.querySelector('canvas');
  return {traces: (p.data || []).length, canvas: !!gl,
          visible: (p.data || []).map(t => t.visible),
          npts: (p.data || []).map(t => (t.x || []).length),
          w: gl ? gl.width : 0, h: gl ? gl.height : 0}; })()"""


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("browser")
    for i in range(5):
        write_shard(root / "shards" / f"obj_{i}.h5", make_content(f"obj_{i}", 8, seed=i))
    make_splits(root / "shards", root / "splits", SplitConfig(seed=0, n_val_objects=1))
    cfg = BenchConfig(splits=("holdout_models",), limit=6, gallery=1, chunk_size=8,
                      batch_size=4, progress=False)  # fmt: skip
    res = run_bench([load_adapter("partial"), load_adapter("oracle"), load_adapter("mirror")],
                    root / "splits", root / "report", cfg)  # fmt: skip
    return write_report(res)["report_html"]


def test_report_in_a_browser(report: Path) -> None:
    assert BROWSER is not None
    url = report.resolve().as_uri()
    with browser_page(BROWSER) as page:
        page.viewport(420, 900, mobile=True)
        page.open(url)
        sw, iw = page.evaluate(_OVERFLOW)
        assert iw == 420, "the viewport meta tag makes a phone lay the page out at its width"
        assert sw <= iw, f"horizontal overflow at 420 px: page {sw} px wide"
        # wide tables scroll inside their own box, the page does not
        boxes = page.evaluate(
            "[...document.querySelectorAll('.tbl')].map(b => [b.scrollWidth, b.clientWidth])"
        )
        assert boxes and any(s > c for s, c in boxes)
        # an interval never breaks inside: every cell is one line
        tall = page.evaluate(
            "[...document.querySelectorAll('td')].filter(td => td.getClientRects().length"
            " && td.getBoundingClientRect().height > 2.2 * parseFloat("
            "getComputedStyle(td).fontSize)).length"
        )
        assert tall == 0
        v = page.evaluate(_VIEWER)
        assert v["traces"] == 3 and v["canvas"] and v["w"] > 100 and v["h"] > 100, v
        assert v["npts"][0] > 0 and v["npts"][1] > 0 and v["npts"][2] > 0, v
        assert v["visible"] == [True, True, False], v
        page.screenshot(report.with_name("report_420.png"))
        # the toggles: ground truth on, partial off
        page.evaluate("document.getElementById('scv-gt').click()")
        page.evaluate("document.getElementById('scv-partial').click()")
        assert page.evaluate(_VIEWER)["visible"] == [False, True, True]
        page.evaluate("document.getElementById('scv-partial').click()")
        for width in (1280, 1920):
            page.viewport(width, 1000, mobile=False)
            page.open(url)
            sw, iw = page.evaluate(_OVERFLOW)
            assert sw <= iw, f"horizontal overflow at {width} px: page {sw} px wide"
            if width == 1280:
                page.screenshot(report.with_name("report_1280.png"))
                page.evaluate("document.getElementById('scv').scrollIntoView()")
                r = page.evaluate(
                    "(() => { const r = document.getElementById('scv').getBoundingClientRect();"
                    " return [r.left + scrollX, r.top + scrollY, r.width, r.height]; })()"
                )
                page.screenshot(report.with_name("viewer.png"),
                                {"x": r[0], "y": r[1], "width": r[2], "height": r[3]})  # fmt: skip
        errors = page.errors()
    assert not errors, errors
    for name in ("report_420.png", "report_1280.png", "viewer.png"):
        p = report.with_name(name)
        assert p.is_file() and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
