"""report.html: a page that opens offline, checked in a real headless browser (Debian's
chromium driven by Playwright) for its tables, figures and trajectory viewer; the output
flags of compare and sweep (--format, --dpi, --quiet, --show-seed, --gif)."""

from pathlib import Path

import pytest
from PIL import Image

from trajtrack.cli import main
from trajtrack.report_html import image_html, markdown_rows, write_html, write_tune_html

CHROMIUM = Path("/usr/bin/chromium")
SWEEP = """controller = "simple"
[scenario]
steps = 20
robot_radius = 0.1
[[variant]]
name = "slow"
options = {k_v = 0.5}
[[variant]]
name = "base"
[[variant]]
name = "fast"
options = {k_v = 2.0}
"""


@pytest.fixture(scope="module")
def sweep_out(tmp_path_factory):
    """A sweep of three variants of the simple controller over seeds 0-1, 20 steps, as SVG."""
    tmp = tmp_path_factory.mktemp("sweep")
    (tmp / "s.toml").write_text(SWEEP)
    out = tmp / "out"
    assert main(["sweep", str(tmp / "s.toml"), "--seeds", "2", "--out", str(out), "--format", "svg", "--dpi", "60",
                 "--show-seed", "1", "--quiet"]) == 0
    return out


def test_sweep_writes_report_html_beside_report_md_and_quiet_prints_one_line(sweep_out, capsys):
    names = {p.name for p in sweep_out.iterdir()}
    assert {"report.md", "report.html", "trajectories.svg", "errors.svg", "timing.svg", "sweep.svg"} <= names
    assert not any(n.endswith(".png") for n in names)
    page = (sweep_out / "report.html").read_text()
    assert "data:image/svg+xml;base64," in page and "Plotly" in page
    assert 'src="http' not in page and "<link" not in page            # nothing to fetch
    assert "seed 1" in page


def test_study_flags_are_checked_before_any_work(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(SWEEP)
    for flags, needle in ((["--show-seed", "7"], "--show-seed"), (["--format", "jpg"], "--format"),
                          (["--dpi", "10"], "--dpi"), (["--dpi", "x"], "--dpi")):
        code = main(["sweep", str(tmp_path / "s.toml"), "--seeds", "2", "--out", str(tmp_path / "o"), *flags])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1 and needle in err, err
        assert not (tmp_path / "o").exists()


def test_compare_gif_shows_every_controller_at_800_px(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("steps = 10\n")
    out = tmp_path / "o"
    assert main(["compare", "--controllers", "simple", "--seeds", "1", "--config", str(cfg), "--gif", "--quiet",
                 "--dpi", "60", "--format", "pdf", "--out", str(out)]) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    assert len(printed) == 1 and printed[0].startswith("wrote ") and "report.html" in printed[0]
    with Image.open(out / "compare.gif") as im:
        assert im.size == (800, 800) and im.n_frames == 6
    assert (out / "trajectories.pdf").read_bytes()[:4] == b"%PDF"
    assert "data:image/png;base64," in (out / "report.html").read_text()   # a PDF is shown as PNG


def test_markdown_tables_and_images():
    assert markdown_rows("| a | b |\n| --- | --- |\n| 1 | `x` |\n| 2 | y |") == (["a", "b"], [["1", "`x`"], ["2", "y"]])
    assert markdown_rows("(no pairs)") is None
    with pytest.raises(ValueError, match="PNG or SVG"):
        image_html("f.pdf", b"%PDF-1.4")


def test_write_html_without_runs_has_no_plotly(tmp_path):
    path = write_html(tmp_path / "r.html", "t", {"T": (["k", "v"], [["a", 1]])}, {})
    text = path.read_text()
    assert "<table class=\"sortable\">" in text and "Plotly" not in text


def _browser():
    if not CHROMIUM.exists():
        pytest.skip("no /usr/bin/chromium (Debian's chromium; .ci/run installs it)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (the test extra)")
    return sync_api.sync_playwright()


def test_report_html_in_a_headless_browser(sweep_out):
    with _browser() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox"])
        try:
            page = browser.new_page()
            fetched, errors = [], []
            page.route("http*://**", lambda route: (fetched.append(route.request.url), route.abort()))
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto((sweep_out / "report.html").as_uri())
            page.wait_for_function("document.getElementById('trajectory-viewer')?.dataset.step === '0'",
                                   timeout=30000)
            _check_tables(page)
            widths = page.eval_on_selector_all("img", "els => els.map(e => e.complete && e.naturalWidth)")
            assert len(widths) == 4 and all(w > 0 for w in widths), widths
            _check_viewer(page)
            assert not fetched and not errors, (fetched, errors)
        finally:
            browser.close()


def _check_tables(page):
    """Every table has rows; a click on a column head sorts its rows, a second reverses them."""
    rows = page.eval_on_selector_all("table.sortable", "ts => ts.map(t => t.tBodies[0].rows.length)")
    assert len(rows) == 3 and rows[0] == 3, rows          # summary, paired differences, set-up
    column = "t => Array.from(t.tBodies[0].rows).map(r => parseFloat(r.cells[1].textContent))"
    before = page.eval_on_selector("table.sortable", column)
    head = page.locator("table.sortable").first.locator("thead th").nth(1)
    head.click()
    up = page.eval_on_selector("table.sortable", column)
    head.click()
    down = page.eval_on_selector("table.sortable", column)
    assert up == sorted(before) and down == sorted(before, reverse=True) and up != down
    assert head.get_attribute("aria-sort") == "descending"


def _check_viewer(page):
    """The slider moves every robot: its trace's data and its marker on the screen."""
    state = """() => { const gd = document.getElementById('trajectory-viewer'), D = trajtrackViewer.data();
        return D.runs.map(r => [gd.data[r.robot].x[0], gd.data[r.robot].y[0],
            gd.querySelectorAll('.scatterlayer .trace')[r.robot].querySelector('.point').getAttribute('transform')]); }"""
    start = page.evaluate(state)
    assert len(start) == 3
    page.focus("#viewer-slider")
    page.keyboard.press("End")
    end = page.evaluate(state)
    assert page.input_value("#viewer-slider") == "20" and page.text_content("#viewer-time") == "t = 10.0 s"
    for a, b in zip(start, end):
        assert a[:2] != b[:2] and a[2] != b[2], (a, b)


def test_the_tune_page_has_the_baseline_the_trials_and_their_figure(tmp_path):
    from trajtrack.tuning import Scored, TuneResult

    trials = [{"config": {"Qx": 2.0 * (i + 1), "q": 0.1 * (i + 1)}, "score": v, "value": abs(v) if v < 99 else 5.0,
               "unsafe": 0 if v < 99 else 3} for i, v in enumerate((4.0, 3.0, float("inf")))]
    result = TuneResult("cec", "aligned.error_trans", {"horizon": 9}, 3.0, trials, Scored((0, 2), 3.0, 0),
                        Scored((0, 2), 3.5, 0), {"best, held-out": Scored((1000, 1002), 3.2, 0)})
    text = write_tune_html(result, tmp_path / "t.html").read_text()
    assert text.count('<table class="sortable">') == 2 and "data:image/png;base64," in text
    for needle in ("defaults", "best, held-out", "1000–1001", "no: an unsafe run", "horizon = 9"):
        assert needle in text, needle
