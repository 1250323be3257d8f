"""HTML reports: self-contained, atomic, small; checked in a real headless browser."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from orbitsr.cli import main
from orbitsr.comparison import compare
from orbitsr.discovery import discover
from orbitsr.io import write_run
from orbitsr.loadshare import load_share
from orbitsr.report import SECTIONS, write_report
from orbitsr.report import sections as report_sections
from orbitsr.sim import load_case, simulate

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
try:
    import playwright.sync_api  # noqa: F401

    HAVE_PLAYWRIGHT = True
except ImportError:
    HAVE_PLAYWRIGHT = False
requires_browser = pytest.mark.skipif(
    CHROMIUM is None or not HAVE_PLAYWRIGHT,
    reason="requires Debian's chromium (apt-get install chromium) and the playwright package",
)


@pytest.fixture(scope="module")
def full_report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("report")
    rated = simulate(load_case("grc-rated"), seconds=600.0)
    other = simulate(load_case("grc-p200kN"), seconds=600.0, seed=1)
    path = write_run(rated.run, folder / "rated.h5")
    run = rated.run
    run.name = str(path)
    found = discover(run)
    index = write_report(
        folder / "out",
        run,
        discovery=found,
        loadshare=load_share(run),
        comparison=compare(run, [other.run]),
        command="orbitsr report rated.h5",
        seed=0,
    )
    return index, path


def test_every_section_is_rendered(full_report):
    html = full_report[0].read_text()
    for s in SECTIONS:
        if s.name not in ("gap", "batch", "laws"):  # test_gap.py, test_batch.py, test_laws.py
            assert f'<section id="{s.name}">' in html, s.name
    assert "<math" in html  # the equation is typeset, no script needed
    assert re.search(r"E_C is the carrier_1p amplitude / cos α .*= 56\.\d{3} µm", html)
    assert html.count("<svg") >= 10


def test_report_is_self_contained(full_report):
    html = full_report[0].read_text()
    assert "<script" not in html
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//)""", html)
    assert "url(http" not in html
    assert "default-src 'none'" in html  # the page may not fetch anything


def test_a_ten_minute_report_stays_under_5_mb(full_report):
    assert full_report[0].stat().st_size < 5 * 2**20


def test_provenance_names_version_engine_seed_checksum_and_command(full_report):
    import hashlib

    import orbitsr

    index, run_path = full_report
    html = index.read_text()
    assert hashlib.sha256(run_path.read_bytes()).hexdigest() in html
    assert orbitsr.__version__ in html
    assert "orbitsr report rated.h5" in html
    assert "embedded" in html


def test_sections_without_data_are_left_out(tmp_path):
    run = simulate(load_case("grc-rated"), seconds=60.0).run
    html = write_report(tmp_path, run).read_text()
    assert '<section id="spectra">' in html and '<section id="kinematics">' in html
    assert '<section id="pareto">' not in html and '<section id="loadshare">' not in html


def test_a_failed_report_leaves_the_previous_one_intact(tmp_path):
    run = simulate(load_case("grc-rated"), seconds=60.0).run
    index = write_report(tmp_path, run)
    before = index.read_bytes()

    def boom(inp):
        raise RuntimeError("figure failed")

    victim = report_sections.SECTIONS[1]
    report_sections.SECTIONS[1] = report_sections.Section(victim.name, victim.title, boom)
    try:
        with pytest.raises(RuntimeError, match="figure failed"):
            write_report(tmp_path, run)
    finally:
        report_sections.SECTIONS[1] = victim
    assert index.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.html", "report.html"]


def test_cli_discover_report_default_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = write_run(simulate(load_case("grc-rated"), seconds=60.0).run, tmp_path / "rated.h5")
    result = CliRunner().invoke(main, ["discover", str(path), "--report"])
    assert result.exit_code == 0, result.output
    folder = tmp_path / "reports" / "rated"
    assert sorted(p.name for p in folder.iterdir()) == ["discover.html", "index.html"]


def _links(index) -> list[str]:
    return re.findall(r'<a href="([^"]+)">', index.read_text())


def test_two_commands_on_one_run_keep_both_reports_and_an_index(tmp_path):
    """discover --report then loadshare --report: neither replaces the other (issue 18.2)."""
    path = write_run(simulate(load_case("grc-rated"), seconds=60.0).run, tmp_path / "rated.h5")
    out = tmp_path / "rep"
    cli = CliRunner()
    first = cli.invoke(main, ["discover", str(path), "--report", str(out)])
    assert first.exit_code == 0, first.output
    discovered = (out / "discover.html").read_bytes()
    assert _links(out / "index.html") == ["discover.html"]
    second = cli.invoke(main, ["loadshare", str(path), "--report", str(out)])
    assert second.exit_code == 0, second.output
    names = sorted(p.name for p in out.iterdir())
    assert names == ["discover.html", "index.html", "loadshare.html"]
    assert (out / "discover.html").read_bytes() == discovered  # untouched
    assert '<section id="pareto">' in discovered.decode()
    assert '<section id="loadshare">' in (out / "loadshare.html").read_text()
    index = (out / "index.html").read_text()
    assert _links(out / "index.html") == ["discover.html", "loadshare.html"]
    # each listed by its title, the page's answer (issue 27)
    assert "Sun orbit of rated.h5: R² = " in index
    assert "Planet load share of rated.h5: planet " in index
    assert "<script" not in index and "default-src 'none'" in index
    # every report links back to the index
    assert 'href="index.html"' in (out / "loadshare.html").read_text()
    assert f"{out / 'loadshare.html'}" in second.output


def test_report_names_follow_the_part_given(tmp_path):
    from orbitsr.report import report_name

    assert report_name(discovery=object()) == "discover"
    assert report_name(gap=object(), batch=None) == "gap"  # what `orbitsr gap` passes
    assert report_name(comparison=object()) == "compare"
    assert report_name(discovery=object(), loadshare=object()) == "report"
    assert report_name() == "report"
    run = simulate(load_case("grc-rated"), seconds=20.0).run
    with pytest.raises(ValueError, match="index"):
        write_report(tmp_path, run, name="index")
    with pytest.raises(ValueError, match="letters"):
        write_report(tmp_path, run, name="../x")


def test_an_index_html_of_an_older_orbitsr_is_kept_not_replaced(tmp_path):
    """Before one file per command, a full report was index.html: it becomes a listed file."""
    old = "<!DOCTYPE html><html><head><title>orbitsr report: old.h5</title></head></html>"
    (tmp_path / "index.html").write_text(old)
    run = simulate(load_case("grc-rated"), seconds=20.0).run
    write_report(tmp_path, run, name="report")
    assert (tmp_path / "index-earlier.html").read_text() == old
    assert _links(tmp_path / "index.html") == ["report.html", "index-earlier.html"]
    write_report(tmp_path, run, name="report")  # our own index is simply rewritten
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "index-earlier.html",
        "index.html",
        "report.html",
    ]


def _browser(p):
    return p.chromium.launch(
        executable_path=CHROMIUM,
        args=[
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
        ],
    )


# Bounding boxes of every element whose id starts with a prefix, grouped by figure.
_BOXES = """prefix => Array.from(document.querySelectorAll(`[id^="${prefix}"]`)).map(e => {
  const r = e.getBoundingClientRect();
  return {id: e.id, x0: r.left, y0: r.top, x1: r.right, y1: r.bottom};
})"""


def _overlapping(boxes):
    return [
        (a["id"], b["id"])
        for i, a in enumerate(boxes)
        for b in boxes[i + 1 :]
        if a["x0"] < b["x1"] and b["x0"] < a["x1"] and a["y0"] < b["y1"] and b["y0"] < a["y1"]
    ]


@requires_browser
def test_report_in_a_real_headless_browser(full_report, tmp_path):
    from playwright.sync_api import sync_playwright

    index = full_report[0]
    errors: list[str] = []
    outside: list[str] = []
    with sync_playwright() as p:
        browser = _browser(p)
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on(
            "request",
            lambda r: outside.append(r.url) if not r.url.startswith(("file:", "data:")) else None,
        )
        page.goto(index.as_uri(), wait_until="load")
        sizes = page.eval_on_selector_all(
            ".figure svg",
            "els => els.map(e => {"
            " const r = e.getBoundingClientRect(); return [r.width, r.height]; })",
        )
        maths = page.eval_on_selector_all(
            "math", "els => els.map(e => e.getBoundingClientRect().width)"
        )
        shot = tmp_path / "report.png"
        page.screenshot(path=str(shot), full_page=True)
        browser.close()
    assert errors == []
    assert outside == []
    assert len(sizes) >= 10 and all(w > 50 and h > 50 for w, h in sizes)
    assert maths and all(w > 5 for w in maths)
    from PIL import Image

    pixels = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert pixels.shape[0] > 3000  # every section laid out
    assert pixels.std() > 10  # not blank


@requires_browser
def test_report_layout_at_1280_px(full_report):
    """Issue 18 item 6, measured in Chromium at 1280 px."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = _browser(p)
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        page.goto(full_report[0].as_uri(), wait_until="load")
        width = page.evaluate("document.documentElement.scrollWidth")
        # every table's right edge against its card's (the section's inner right edge)
        tables = page.evaluate(
            """() => Array.from(document.querySelectorAll('section table')).map(t => {
              const s = t.closest('section'), cs = getComputedStyle(s);
              return [s.id, t.getBoundingClientRect().right,
                      s.getBoundingClientRect().right - parseFloat(cs.paddingRight)];
            })"""
        )
        # lines each number of the Pareto table takes
        pareto_lines = page.evaluate(
            """() => Array.from(document.querySelectorAll('#pareto td:not(.l)')).map(td => {
              const r = document.createRange(); r.selectNodeContents(td);
              const tops = new Set(Array.from(r.getClientRects()).map(b => Math.round(b.top)));
              return [td.textContent, tops.size];
            })"""
        )
        whirl = [page.evaluate(_BOXES, f"whirl-label-{k}") for k in (0, 1)]
        whirl_titles = page.evaluate(_BOXES, "whirl-title")
        spectra = [page.evaluate(_BOXES, f"spectra-label-{k}") for k in ("00", "01", "10", "11")]
        spectra_titles = page.evaluate(_BOXES, "spectra-title")
        whirl_peaks = page.evaluate("document.querySelectorAll('#spectra table tr').length - 1")
        # height of each spectrum line against the height of its axes
        fill = page.evaluate(
            """() => ['00', '01', '10', '11'].map(k => {
              const l = document.getElementById(`spectra-line-${k}`).getBoundingClientRect();
              const a = document.getElementById(`spectra-axes-${k}`).getBoundingClientRect();
              return l.height / a.height;
            })"""
        )
        order = page.evaluate(
            """() => ['Y', 'Z'].map(n => {
              const m = document.getElementById(`series-model-${n}`);
              const d = document.getElementById(`series-measured-${n}`);
              return m.compareDocumentPosition(d) & Node.DOCUMENT_POSITION_FOLLOWING;
            })"""
        )
        browser.close()
    assert width <= 1280, f"the page is {width} px wide in a 1280 px window"
    outside = [(s, right, card) for s, right, card in tables if right > card + 0.5]
    assert outside == [], f"tables past their card: {outside}"
    assert len(pareto_lines) >= 4 * 5
    assert [t for t, n in pareto_lines if n != 1] == [], "a Pareto number wraps"
    # every whirl peak of the table is labelled, and no label touches another or a title
    assert sum(len(b) for b in whirl) == whirl_peaks == 9
    for boxes in whirl:
        assert _overlapping(boxes + whirl_titles) == []
    for boxes in spectra:
        assert boxes, "a spectrum panel without labels"
        assert _overlapping(boxes + spectra_titles) == []
    # each panel its own scale: the 0.8 µm mesh peak fills most of the 25-40 Hz panel
    # (on the 0-60 µm axis of the low band it would be 1 % of it)
    assert all(0.4 < f < 0.7 for f in fill), fill
    assert all(order), "the grey measured trace is drawn under the model line"


def test_the_sun_2p_panel_shows_a_few_periods_not_a_solid_block(full_report):
    """The 30 s window held 126 periods of sun_2p (4.2 Hz); each panel now shows 8 of its own."""
    html = full_report[0].read_text()
    path = re.search(r'<g id="component-model-sun_2p">\s*<path d="([^"]+)"', html).group(1)
    xy = np.array([float(v) for v in re.findall(r"-?\d+\.?\d*", path)]).reshape(-1, 2)
    y = xy[:, 1]
    crests = np.flatnonzero((y[1:-1] < y[:-2]) & (y[1:-1] <= y[2:])) + 1  # SVG y points down
    assert len(crests) in (7, 8, 9)
    assert np.diff(xy[crests, 0]).min() > 50  # points apart on a 648-point-wide figure
