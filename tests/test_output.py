"""Issue 27: every page and every terminal answer leads with the answer, in engineering units.

Pages open with the section that answers their question, and its first heading
names the answer with a number and its unit; every SE is in its value's unit;
legends sit beside the data; amplitude axes show no negative ticks; piped
output at 80 columns never cuts a number; a closed stdout does not stop the
report; one name per thing.
"""

from __future__ import annotations

import html as html_text
import io
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from orbitsr.batch import batch
from orbitsr.comparison import compare
from orbitsr.discovery import discover
from orbitsr.display import angle, length, quantity, ratio
from orbitsr.io import open_run, write_run
from orbitsr.loadshare import load_share
from orbitsr.report import figures, write_report
from orbitsr.report.mathml import mathml
from orbitsr.sim import load_case, simulate

ROOT = Path(__file__).resolve().parents[1]
RATED = ROOT / "datasets" / "grc-rated.h5"
DYNAMIC = ROOT / "datasets" / "grc-rated-dynamic.h5"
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
# the section each page opens with
ANSWER = {
    "discover": "summary",
    "report": "summary",
    "compare": "compare",
    "loadshare": "loadshare",
    "batch": "batch",
}


def _cli(*args: str, columns: int = 80, **kwargs):
    env = {**os.environ, "COLUMNS": str(columns)}
    cmd = [sys.executable, "-m", "orbitsr.cli", *args]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, **kwargs)


# -- numbers for people ---------------------------------------------------------------


def test_an_se_is_written_in_its_values_unit_with_two_significant_figures():
    assert length(5.687155e-05, 3.4395e-08) == "56.872 ± 0.034 µm"
    assert length(4.517e-05, 1.1e-06) == "45.2 ± 1.1 µm"
    assert length(6.0e-08, 5.9e-08) == "0.060 ± 0.059 µm"
    assert length(2.5e-3, 1e-5) == "2.500 ± 0.010 mm"
    # "± 0.0000 rad" of issue 27: an SE below 0.01 rad is written in mrad, value and SE
    assert angle(-0.255208, 0.0006048) == "-255.21 ± 0.60 mrad"
    assert angle(2.69, 0.094) == "+2.690 ± 0.094 rad"
    assert angle(1.0, 3e-6) == "+1000000.0 ± 3.0 µrad"
    assert ratio(0.236, 0.018) == "+23.6 ± 1.8 %"
    assert quantity(4.5e-9, 2e-10, "m/N") == "4.50 ± 0.20 µm/kN"
    assert length(7.849e-6, 1e-13).endswith("± 1.0e-07 µm")  # never "± 0.000000"


# -- pages open with their answer -----------------------------------------------------


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """One page of each kind, from 120 s runs at three non-torque loads."""
    folder = tmp_path_factory.mktemp("pages")
    runs = []
    for case, seed in (("grc-rated", 0), ("grc-p200kN", 1), ("grc-m200kN", 2)):
        sim = simulate(load_case(case), seconds=120.0, seed=seed)
        path = write_run(sim.run, folder / f"{case}.h5")
        runs.append(open_run(path))
    rated = runs[0]
    found = discover(rated)
    shares = load_share(rated)
    table = compare(rated, runs[1:])
    trends = batch([r.name for r in runs], window_s=60.0, workers=1)
    out = folder / "out"
    made = {
        "discover": write_report(out, rated, discovery=found),
        "loadshare": write_report(out, rated, loadshare=shares),
        "compare": write_report(out, rated, comparison=table),
        "batch": write_report(out, rated, batch=trends),
        "report": write_report(
            out, rated, discovery=found, loadshare=shares, comparison=table, name="report"
        ),
    }
    docs = {"discover": found.to_dict(), "loadshare": shares.to_dict(), "compare": table}
    return made, docs


def _h1(page: Path) -> str:
    text = re.search(r"<h1>(.*?)</h1>", page.read_text(), re.S).group(1)
    return html_text.unescape(text)


def _first_section(page: Path) -> str:
    return re.search(r'<main>\s*<section id="([^"]+)"', page.read_text()).group(1)


@pytest.mark.slow
def test_every_page_opens_with_its_answer_section(pages):
    made, _ = pages
    assert {kind: _first_section(page) for kind, page in made.items()} == ANSWER


@pytest.mark.slow
def test_the_discover_title_names_eqs_4_5_with_their_values(pages):
    made, docs = pages
    a = docs["discover"]["analytic"]
    for kind in ("discover", "report"):
        title = _h1(made[kind])
        assert f"R² = {docs['discover']['r2']:.4f}" in title
        for amp in ("E_C", "E_M", "E_S"):
            got = re.search(rf"{amp} = ([\d.]+) ± ([\d.]+) µm", title)
            assert got, (amp, title)
            # the number shown is the JSON's value in µm, to the digits its SE warrants
            assert float(got.group(1)) == pytest.approx(a["parameters"][amp] * 1e6, abs=1e-3)
            assert float(got.group(2)) == pytest.approx(a["standard_errors"][amp] * 1e6, rel=0.05)


@pytest.mark.slow
def test_the_loadshare_title_names_the_worst_planet_and_its_share(pages):
    made, docs = pages
    doc = docs["loadshare"]
    worst = doc["worst_planet"]
    mean = doc["kgamma_planet"][worst]["mean"]
    title = _h1(made["loadshare"])
    assert f"planet {worst} carries the most, Kγ = {mean:.3f}" in title
    assert f"{(mean - 1) * 100:+.1f} %" in title


@pytest.mark.slow
def test_the_compare_title_names_the_largest_change_in_um(pages):
    made, docs = pages
    c = docs["compare"].to_dict()
    base = c["runs"][0]
    # the known answer of these cases: the 2p of the main shaft grows most at +200 kN
    title = _h1(made["compare"])
    assert "Table 2" in title and "main_shaft_2p changes most" in title
    plus = next(r for r in c["runs"] if "+200" in r["label"])
    a0 = base["components"]["main_shaft_2p"]["amplitude_m"] * 1e6
    a1 = plus["components"]["main_shaft_2p"]["amplitude_m"] * 1e6
    assert f"{a0:.2f} → {a1:.2f} µm" in title
    assert a1 > 3 * a0


@pytest.mark.slow
def test_the_batch_title_and_trend_are_against_the_operating_point(pages):
    made, _ = pages
    title = _h1(made["batch"])
    assert "against non-torque load" in title
    assert "over -200 to +200 kN" in title and re.search(r"[\d.]+ to [\d.]+ µm", title)
    page = made["batch"].read_text()
    # the trend table has one column per load, in kN
    assert re.search(r"<th>-200 kN</th><th>0 kN</th><th>\+200 kN</th>", page)
    assert "non-torque load (kN)" in page  # the trend figure's x axis


@pytest.mark.slow
def test_every_se_on_every_page_has_its_values_unit(pages):
    made, _ = pages
    for kind, page in made.items():
        text = html_text.unescape(re.sub(r"<[^>]+>", " ", page.read_text()))
        text = re.sub(r"\s+", " ", text)
        text = re.sub(r"value ± (SE|standard error)", "", text)  # column headings
        n = text.count("±")
        pairs = re.findall(r"([-+]?\d[\d.]*) ± (\d[\d.e-]*) (µm|mm|nm|rad|mrad|µrad|%)", text)
        assert len(pairs) == n, (kind, n, len(pairs))
        assert not [p for p in pairs if float(p[1]) == 0.0], kind  # never "± 0.0000"


@pytest.mark.slow
def test_every_se_in_the_discover_json_has_its_values_unit(pages):
    _, docs = pages
    doc = docs["discover"]

    def walk(node):
        if isinstance(node, dict):
            for key in node:
                m = re.fullmatch(r"(.*)_se_(m|rad)", key)
                if m:
                    assert f"{m.group(1)}_{m.group(2)}" in node, key
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(doc)
    a = doc["analytic"]
    assert set(a["standard_errors"]) <= set(a["units"])
    assert {a["units"][k] for k in ("E_C", "epsilon_P")} == {"m"}
    assert {a["units"][k] for k in ("theta_C", "beta_P")} == {"rad"}


# -- figures --------------------------------------------------------------------------


@pytest.fixture
def drawn(monkeypatch):
    """Every figure the report draws, kept (``svg`` is called last on each)."""
    kept = []
    real = figures.svg

    def keep(fig):
        kept.append(fig)
        return real(fig)

    monkeypatch.setattr(figures, "svg", keep)
    return kept


@pytest.mark.slow
def test_no_legend_covers_a_plotting_area_and_no_amplitude_axis_goes_negative(drawn, tmp_path):
    run = open_run(RATED)
    found = discover(run)
    write_report(tmp_path, run, discovery=found, loadshare=load_share(run), name="report")
    legends = amplitude_axes = 0
    for fig in drawn:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        renderer = FigureCanvasAgg(fig).get_renderer()
        fig.draw(renderer)
        areas = [ax.get_window_extent(renderer) for ax in fig.axes]
        for ax in fig.axes:
            legend = ax.get_legend()
            if legend is not None:
                legends += 1
                box = legend.get_window_extent(renderer)
                for area in areas:
                    overlap = (
                        min(box.x1, area.x1) - max(box.x0, area.x0),
                        min(box.y1, area.y1) - max(box.y0, area.y0),
                    )
                    assert min(overlap) <= 0.5, (ax.get_title(), legend.get_texts()[0])
            label = ax.get_ylabel()
            if "amplitude" in label or "gauge load" in label or "Kγ" in label:
                amplitude_axes += 1
                lo, hi = ax.get_ylim()
                ticks = [t for t in ax.get_yticks() if lo <= t <= hi]
                assert min(ticks) >= 0, (label, ticks)
    assert legends >= 6  # orbit, 2 series, components, Pareto, Kγ, pins
    assert amplitude_axes >= 8  # 4 spectra, 2 whirl, Kγ, pins


def test_a_long_variable_name_is_typeset_whole():
    load, theta = sp.symbols("non_torque_load_kN theta_C")
    text = mathml("A", 1e-6 * (3 + 2 * load) + 1e-6 * sp.cos(theta), scale=1e6)
    assert '<mi mathvariant="normal">non_torque_load_kN</mi>' in text
    assert "<mi>non</mi>" not in text
    assert "<msub><mi>&#952;</mi><mi>C</mi></msub>" in text  # theta_C keeps its subscript


# -- terminal -------------------------------------------------------------------------


@pytest.mark.slow
def test_piped_discover_at_80_columns_cuts_no_number(tmp_path):
    """The dynamic run's term table was 'phase -0.9…' and 'ΔR² 9.51e-…' (issue 27 item 5)."""
    doc_path = tmp_path / "d.json"
    got = _cli("discover", str(DYNAMIC), "--json", str(doc_path))
    assert got.returncode == 0, got.stderr
    assert "…" not in got.stdout
    doc = json.loads(doc_path.read_text())
    for t in doc["terms"]:
        for number in (
            f"{t['frequency_hz']:.4f}",
            f"{t['amplitude_m'] * 1e6:.3f}",
            f"{t['phase_rad']:+.3f}",
            f"{t['backward_amplitude_m'] * 1e6:.3f}",
            f"{t['r2_drop']:.2e}",
        ):
            assert re.search(rf"(^|\s){re.escape(number)}(\s|$)", got.stdout, re.M), number
    a = doc["analytic"]
    assert length(a["parameters"]["E_C"], a["standard_errors"]["E_C"]) in got.stdout


@pytest.mark.slow
def test_piped_compare_and_loadshare_at_80_columns_cut_no_number(tmp_path):
    runs = []
    for case, seed in (("grc-rated", 0), ("grc-p200kN", 1), ("grc-m200kN", 2)):
        sim = simulate(load_case(case), seconds=60.0, seed=seed)
        runs.append(str(write_run(sim.run, tmp_path / f"{case}.h5")))
    doc_path = tmp_path / "c.json"
    got = _cli("compare", runs[0], runs[1], runs[2], runs[1], "--json", str(doc_path))
    assert got.returncode == 0, got.stderr
    assert "…" not in got.stdout
    for r in json.loads(doc_path.read_text())["runs"]:
        for c in r["components"].values():
            assert f"{c['amplitude_m'] * 1e6:.2f}" in got.stdout
    got = _cli("loadshare", str(RATED))
    assert got.returncode == 0 and "…" not in got.stdout


def test_a_table_too_wide_for_80_columns_is_split_not_cut():
    from rich.console import Console
    from rich.table import Table

    from orbitsr.cli.tables import fit

    table = Table(title="wide")
    table.add_column("name", no_wrap=True)
    numbers = [f"{k * 1.234567e-5:.6e}" for k in range(1, 10)]
    for k in range(9):
        table.add_column(f"col{k}", justify="right", no_wrap=True)
    table.add_row("sun_2p_sideband_minus_1p", *numbers)
    buf = io.StringIO()
    con = Console(file=buf, width=80, highlight=False)
    con.print(fit(table, con))
    out = buf.getvalue()
    assert "…" not in out
    assert all(n in out for n in numbers)
    assert max(len(line) for line in out.splitlines()) <= 80
    assert out.count("sun_2p_sideband_minus_1p") >= 2  # each part keeps the name


@pytest.mark.slow
def test_a_closed_stdout_still_writes_the_report(tmp_path):
    """`orbitsr discover RUN --report DIR | head -2` exited 1 and wrote nothing."""
    read, write = os.pipe()
    os.close(read)  # the reader is gone before the first line: every write fails
    env = {**os.environ, "COLUMNS": "80"}
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "orbitsr.cli", "discover", str(RATED), "--report"],
            cwd=tmp_path,
            stdout=write,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
    finally:
        os.close(write)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "Error" not in proc.stderr
    assert (tmp_path / "reports" / "grc-rated" / "discover.html").is_file()
    assert (tmp_path / "reports" / "grc-rated" / "index.html").is_file()


@pytest.mark.slow
def test_head_1_still_writes_the_report_and_the_json(tmp_path):
    script = (
        f"set -o pipefail; {sys.executable} -m orbitsr.cli discover {RATED} "
        f"--report {tmp_path / 'r'} --json {tmp_path / 'd.json'} | head -1"
    )
    got = subprocess.run(["bash", "-c", script], capture_output=True, text=True)
    assert got.returncode == 0, got.stderr
    assert got.stdout.startswith(f"{RATED}: the sun's orbit")
    assert (tmp_path / "r" / "discover.html").is_file()
    assert json.loads((tmp_path / "d.json").read_text())["r2"] > 0.99


# -- one name per thing ---------------------------------------------------------------


@pytest.mark.slow
def test_a_missing_paper_term_is_absent_in_the_terminal_and_the_html(tmp_path):
    """The dynamic run has no sun 2p (its spline coupling is a sun 1x, docs/simulator.md)."""
    got = _cli("discover", str(DYNAMIC), "--report", str(tmp_path))
    assert got.returncode == 0, got.stderr
    row = next(line for line in got.stdout.splitlines() if "sun_2p (E_S)" in line)
    assert row.split("│")[-2].strip() == "absent"
    page = (tmp_path / "discover.html").read_text()
    summary = page[page.index('<section id="summary">') : page.index('<section id="kinematics">')]
    assert "not found" not in summary and "not found" not in got.stdout
    row = r"sun_2p</td>\s*<td class=\"l\">E_S</td>.*?<td class=\"l\">absent</td>"
    assert re.search(row, summary)


@pytest.mark.slow
def test_the_sun_runout_has_one_name_in_the_truth_and_in_discover():
    truth = json.loads(DYNAMIC.with_suffix("").with_suffix(".truth.json").read_text())
    names = {c["component"] for c in truth["components"]}
    assert "sun_runout" in names and "sun_1x" not in names
    found = discover(open_run(DYNAMIC))
    assert "sun_runout" in {t.component for t in found.selected.terms}


@pytest.mark.slow
def test_the_batch_figure_is_against_the_operating_point_not_time(pages):
    """The batch figure's dots sit at the three loads (-200, 0, +200 kN), not at 0 and 60 s."""
    made, _ = pages
    page = made["batch"].read_text()
    fig = page[page.index('<section id="batch">') :]
    assert "window start (s)" not in fig[: fig.index("</section>")]


@pytest.mark.slow
@requires_browser
def test_every_page_kind_in_chromium(pages, tmp_path):
    """First heading and section are the answer; no legend box overlaps a plotting area."""
    from playwright.sync_api import sync_playwright

    made, _ = pages
    found = {}
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"]
        )
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        for kind, path in made.items():
            page.goto(path.as_uri(), wait_until="load")
            found[kind] = page.evaluate(
                """() => {
                  const box = e => { const r = e.getBoundingClientRect();
                                     return [r.left, r.top, r.right, r.bottom]; };
                  return {
                    h1: document.querySelector('h1').textContent,
                    first: document.querySelector('main section').id,
                    firstTop: document.querySelector('main section').getBoundingClientRect().top,
                    legends: Array.from(document.querySelectorAll('[id^="legend-"]')).map(
                        e => [e.id, box(e)]),
                    axes: Array.from(document.querySelectorAll('[id^="axes-"]')).map(
                        e => [e.id, box(e)]),
                  };
                }"""
            )
            page.screenshot(path=str(tmp_path / f"{kind}.png"))
        browser.close()
    for kind, got in found.items():
        assert got["first"] == ANSWER[kind], kind
        assert got["firstTop"] < 900, kind  # the answer is on the first screen
        assert re.search(r"\d\s?(µm|%|kN)", got["h1"]), got["h1"]
        assert got["legends"], kind
        for name, (x0, y0, x1, y1) in got["legends"]:
            for area, (a0, b0, a1, b1) in got["axes"]:
                apart = x1 <= a0 + 0.5 or a1 <= x0 + 0.5 or y1 <= b0 + 0.5 or b1 <= y0 + 0.5
                assert apart, (kind, name, area)
    assert np.all([(tmp_path / f"{k}.png").stat().st_size > 10_000 for k in made])


# -- docs -----------------------------------------------------------------------------


def test_docs_cite_no_file_outside_the_repository():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for md in pages:
        text = md.read_text()
        assert "grc-facts" not in text, md.name
        for link in re.findall(r"\]\(([^)#\s]+)", text):
            if not link.startswith(("http://", "https://", "mailto:")):
                assert (md.parent / link).exists(), (md.name, link)
    assert "NREL/TP-5000-47773" in (ROOT / "docs" / "grc.md").read_text()


def test_the_readme_laws_recipe_gives_each_case_its_own_seed(tmp_path):
    """One seed for all five cases gave identical noise: compare showed exact 0 % changes."""
    readme = (ROOT / "README.md").read_text()
    block = readme[readme.index("## How each source depends") :]
    block = block[: block.index("orbitsr laws ")]
    script = block[block.index("```bash") + 7 :]  # up to the laws line
    script = script.replace("orbitsr synth", "echo")  # the commands it would run
    got = subprocess.run(["bash", "-c", script], capture_output=True, text=True, cwd=tmp_path)
    seeds = [line.split("--seed ")[1] for line in got.stdout.splitlines() if "--seed" in line]
    assert len(seeds) == 5 and len(set(seeds)) == 5, got.stdout
