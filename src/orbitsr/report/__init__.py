"""Self-contained HTML reports: one file, figures inlined as SVG, no network.

``write_report(folder, run, discovery=..., loadshare=..., comparison=...)``
renders every registered section (:mod:`orbitsr.report.sections`) that has
data, from the Jinja templates in this package, and writes
``folder/index.html`` atomically.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import sys
import time
from pathlib import Path
from typing import Any

from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape
from markupsafe import Markup

from orbitsr import __version__
from orbitsr.comparison import Comparison
from orbitsr.discovery import Discovery
from orbitsr.io import write_text_atomic
from orbitsr.loadshare import LoadShare
from orbitsr.report.sections import SECTIONS, ReportInputs, Section, section
from orbitsr.run import Run

__all__ = [
    "SECTIONS",
    "ReportInputs",
    "Section",
    "provenance",
    "render_report",
    "section",
    "write_report",
]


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


def render_report(inputs: ReportInputs) -> str:
    """The report's HTML text."""
    env = _environment()
    rendered = []
    for s in SECTIONS:
        ctx = s.build(inputs)
        if ctx is None:
            continue
        body = env.get_template(s.template).render(**ctx)
        rendered.append({"name": s.name, "title": s.title, "body": Markup(body)})
    css = Markup(env.get_template("report.css").render())
    title = f"orbitsr report: {Path(inputs.run.name).name}"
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
    )


def write_report(
    folder: str | os.PathLike[str],
    run: Run,
    *,
    discovery: Discovery | None = None,
    loadshare: LoadShare | None = None,
    comparison: Comparison | None = None,
    gap: Any = None,
    batch: Any = None,
    command: str | None = None,
    seed: int | None = None,
) -> Path:
    """Render and write ``folder/index.html`` (atomically); returns its path."""
    inputs = ReportInputs(
        run=run,
        discovery=discovery,
        loadshare=loadshare,
        comparison=comparison,
        gap=gap,
        batch=batch,
        provenance=provenance(run, discovery, command, seed),
    )
    html = render_report(inputs)
    target = Path(folder) / "index.html"
    write_text_atomic(target, html)
    return target
