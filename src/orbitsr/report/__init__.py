"""Self-contained HTML reports: one file, figures inlined as SVG, no network.

``write_report(folder, run, discovery=..., loadshare=..., comparison=...)``
renders every registered section (:mod:`orbitsr.report.sections`) that has
data, from the Jinja templates in this package, and writes it atomically to
``folder/<name>.html``, one file per command (``discover.html``, ``gap.html``,
...), so reports of one run never replace each other. ``folder/index.html`` is
then rewritten to link every report in the folder.
"""

from __future__ import annotations

import hashlib
import html as html_text
import importlib.metadata
import os
import re
import sys
import time
from pathlib import Path
from typing import Any

from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape
from markupsafe import Markup

from orbitsr import __version__
from orbitsr.comparison import Comparison
from orbitsr.discovery import Discovery
from orbitsr.display import percent_change
from orbitsr.io import write_text_atomic
from orbitsr.loadshare import LoadShare
from orbitsr.report.sections import SECTIONS, ReportInputs, Section, section
from orbitsr.run import Run

__all__ = [
    "REPORT_FILES",
    "SECTIONS",
    "ReportInputs",
    "Section",
    "provenance",
    "render_report",
    "report_name",
    "section",
    "write_index",
    "write_report",
]

# The file each part gives when it is the only one (the command that makes it).
_PART_NAMES = {
    "discovery": "discover",
    "loadshare": "loadshare",
    "comparison": "compare",
    "gap": "gap",
    "batch": "batch",
    "laws": "laws",
}
# The section that answers each page's question: it comes first, and its context's
# "headline" (the answer with its numbers and units) is the page's title. Pages not
# listed keep the registry's order and the title "orbitsr <kind>: <run>".
_ANSWER = {
    "report": "summary",
    "discover": "summary",
    "compare": "compare",
    "loadshare": "loadshare",
    "batch": "batch",
    "gap": "gap",
    "laws": "laws",
}
# Reports in the order the index lists them; other HTML files follow by name.
_ORDER = ("report", "discover", "gap", "loadshare", "compare", "batch", "laws")
# Every file name a report writes into its folder (or renames there): no input may be one.
REPORT_FILES = (*(f"{name}.html" for name in _ORDER), "index.html")
_INDEX_MARK = '<meta name="orbitsr-index" content="1">'
_TITLE = re.compile(r"<title>(.*?)</title>", re.S)


def _environment() -> Environment:
    env = Environment(
        loader=PackageLoader("orbitsr.report", "templates"),
        autoescape=select_autoescape(["html", "j2"]),
        undefined=StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["um"] = lambda x: "–" if x is None else f"{x * 1e6:.3f}"
    env.filters["g4"] = lambda x: "–" if x is None else f"{x:.4g}"
    env.filters["pct"] = percent_change
    return env


def _sha256(path: str) -> str | None:
    try:
        h = hashlib.sha256()
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        return h.hexdigest()
    except OSError:
        return None


def _engine_version(engine: str) -> str:
    package = {"operon": "pyoperon", "pysr": "pysr"}.get(engine)
    if package is None:
        return f"orbitsr {__version__}"
    try:
        return f"{package} {importlib.metadata.version(package)}"
    except importlib.metadata.PackageNotFoundError:
        return f"{package} (not installed)"


def provenance(
    run: Run,
    discovery: Discovery | None = None,
    command: str | None = None,
    seed: int | None = None,
) -> dict[str, Any]:
    """Where the report came from: versions, engine, seed, input checksum, command."""
    out: dict[str, Any] = {
        "orbitsr": __version__,
        "python": sys.version.split()[0],
        "input": run.name,
        "input_sha256": _sha256(run.name) if os.path.isfile(run.name) else "(in memory)",
        "command": command or "(Python API)",
        "written": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }
    if discovery is not None:
        out["engine"] = discovery.engine
        out["engine_version"] = _engine_version(discovery.engine)
        out["seed"] = seed if seed is not None else 0
        out["discovery_seconds"] = round(discovery.seconds, 3)
    return out


def render_report(inputs: ReportInputs, kind: str = "report") -> str:
    """The report's HTML text; ``kind`` (its file name) is recorded for the index."""
    env = _environment()
    rendered = []
    answer = _ANSWER.get(kind)
    headline = None
    for s in SECTIONS:
        ctx = s.build(inputs)
        if ctx is None:
            continue
        body = env.get_template(s.template).render(**ctx)
        rendered.append({"name": s.name, "title": s.title, "body": Markup(body)})
        if s.name == answer:
            headline = ctx.get("headline")
    # the page's answer first, the evidence after in the registry's order
    rendered.sort(key=lambda r: r["name"] != answer)
    css = Markup(env.get_template("report.css").render())
    title = headline or f"orbitsr {kind}: {Path(inputs.run.name).name}"
    if inputs.gap is not None and inputs.gap.pairs:
        pair = inputs.gap.pairs[0]
        title = (
            f"orbitsr gap: {Path(pair.measured.name).name} (measured) vs "
            f"{Path(pair.simulated.name).name} (simulated)"
        )
    return env.get_template("base.html.j2").render(
        title=title,
        run=inputs.run.name,
        css=css,
        sections=rendered,
        kind=kind,
    )


def report_name(**parts: Any) -> str:
    """The file name (without ``.html``) of a report made of ``parts``.

    A single part names the command that makes it (``gap=...`` gives ``gap``,
    ``discovery=...`` gives ``discover``); several parts, or none, give
    ``report``, the file of ``orbitsr report``.
    """
    given = [k for k, v in parts.items() if v is not None]
    unknown = set(given) - set(_PART_NAMES)
    if unknown:
        raise TypeError(f"unknown report parts: {', '.join(sorted(unknown))}")
    return _PART_NAMES[given[0]] if len(given) == 1 else "report"


def _head(path: Path) -> str:
    # the title sits at the top of the file: no need to read megabytes
    with open(path, encoding="utf-8", errors="replace") as fh:
        return fh.read(8192)


def _listed(folder: Path) -> list[dict[str, Any]]:
    """Every HTML file in ``folder`` but the index (and half-written ``.part`` files)."""
    files = [
        p
        for p in folder.glob("*.html")
        if p.name != "index.html" and not p.name.startswith(".") and p.is_file()
    ]
    rank = {name: k for k, name in enumerate(_ORDER)}
    files.sort(key=lambda p: (rank.get(p.stem, len(rank)), p.name))
    out = []
    for p in files:
        head = _head(p)
        title = _TITLE.search(head)
        stat = p.stat()
        out.append(
            {
                "href": p.name,
                "title": html_text.unescape(title.group(1).strip()) if title else p.name,
                "written": time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(stat.st_mtime)),
                "size": f"{stat.st_size / 1e6:.2f} MB"
                if stat.st_size >= 1e5
                else f"{stat.st_size / 1e3:.0f} kB",
            }
        )
    return out


def _keep_earlier_index(folder: Path) -> None:
    """An ``index.html`` that is not our index (a report of an older orbitsr) is kept."""
    index = folder / "index.html"
    if not index.is_file() or _INDEX_MARK in _head(index):
        return
    n, keep = 1, folder / "index-earlier.html"
    while keep.exists():
        n += 1
        keep = folder / f"index-earlier-{n}.html"
    index.rename(keep)


def write_index(folder: str | os.PathLike[str]) -> Path:
    """Rewrite ``folder/index.html`` (atomically): a link to every report in the folder."""
    folder = Path(folder)
    _keep_earlier_index(folder)
    env = _environment()
    html = env.get_template("index.html.j2").render(
        title=f"orbitsr reports: {folder.name or folder.resolve().name}",
        folder=str(folder),
        css=Markup(env.get_template("report.css").render()),
        mark=Markup(_INDEX_MARK),
        reports=_listed(folder),
    )
    target = folder / "index.html"
    write_text_atomic(target, html)
    return target


def write_report(
    folder: str | os.PathLike[str],
    run: Run,
    *,
    discovery: Discovery | None = None,
    loadshare: LoadShare | None = None,
    comparison: Comparison | None = None,
    gap: Any = None,
    batch: Any = None,
    laws: Any = None,
    command: str | None = None,
    seed: int | None = None,
    name: str | None = None,
) -> Path:
    """Render and write ``folder/<name>.html`` (atomically), then the folder's index.

    Parameters
    ----------
    folder : path
        Created if missing; other reports in it are left alone.
    run : Run
    discovery, loadshare, comparison, gap, batch, laws : optional
        The parts to show; sections without data are left out.
    command, seed : optional
        Recorded in the provenance section.
    name : str, optional
        The file name without ``.html``: letters, digits, ``-`` and ``_``, not
        ``index``. Default: :func:`report_name` of the parts given.

    Returns
    -------
    Path
        The report written (``folder/index.html`` links it).
    """
    parts: dict[str, Any] = dict(
        discovery=discovery,
        loadshare=loadshare,
        comparison=comparison,
        gap=gap,
        batch=batch,
        laws=laws,
    )
    if name is None:
        name = report_name(**parts)
    if not re.fullmatch(r"[A-Za-z0-9_-]+", name) or name == "index":
        raise ValueError(f"report name {name!r}: use letters, digits, - and _, not 'index'")
    inputs = ReportInputs(run=run, provenance=provenance(run, discovery, command, seed), **parts)
    html = render_report(inputs, kind=name)
    target = Path(folder) / f"{name}.html"
    write_text_atomic(target, html)
    write_index(folder)
    return target
