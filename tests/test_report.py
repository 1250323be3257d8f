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
        if s.name not in ("gap", "batch"):  # tests/test_gap.py, tests/test_batch.py
            assert f'<section id="{s.name}">' in html, s.name
    assert "<math" in html  # the equation is typeset, no script needed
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
    assert "orbitsr discover: rated.h5" in index and "orbitsr loadshare: rated.h5" in index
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


@requires_browser
def test_report_in_a_real_headless_browser(full_report, tmp_path):
    from playwright.sync_api import sync_playwright

    index = full_report[0]
    errors: list[str] = []
    outside: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(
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
    assert maths and all(w > 20 for w in maths)
    from PIL import Image

    pixels = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert pixels.shape[0] > 3000  # every section laid out
    assert pixels.std() > 10  # not blank
