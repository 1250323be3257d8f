"""A starting map for ``orbitsr convert``, read from the channel names a source has.

``suggest_map(source)`` matches the names against the usual rig spellings
(``SunProxY``, ``LSS_rpm``, ``Torque_kNm``, ...) and reads units from their
suffixes (:func:`unit_from_name`); whatever it cannot tell is marked
``# CHECK``. The text it writes is always valid TOML.
"""

from __future__ import annotations

import re
from pathlib import Path

from orbitsr.io.sources import SourceTable, open_source
from orbitsr.run import CHANNELS
from orbitsr.units import QUANTITIES

__all__ = ["suggest_map", "unit_from_name"]

_PATTERNS: list[tuple[str, str]] = [
    ("time", r"^(t|time|zeit)([_ ]?\(?s\)?)?$|^time[_ \[(]"),
    ("/speed/sun", r"sun.*(speed|rpm|hz|rad)"),
    ("/sun/y", r"sun.*y|y.*sun"),
    ("/sun/z", r"sun.*z|z.*sun"),
    ("/speed/main_shaft", r"lss|main.?shaft|rotor.?(speed|rpm)|carrier.?speed"),
    ("/loads/torque", r"torque|mx$"),
    ("/loads/bending_y", r"bend.*y|^my$"),
    ("/loads/bending_z", r"bend.*z|^mz$"),
]
_SUGGESTED = (
    "/sun/y",
    "/sun/z",
    "/speed/main_shaft",
    "/speed/sun",
    "/loads/torque",
    "/loads/bending_y",
    "/loads/bending_z",
)

# The unit a channel name ends with ("Torque_kNm", "LSS [rpm]"): the spelling after
# the last separator, and the quantity it measures. Looked up case-insensitively,
# except where case tells units apart (Nm, newton-metre, against nm, nanometre).
_UNIT_TOKENS: dict[str, tuple[str, str]] = {
    "um": ("length", "um"),
    "µm": ("length", "um"),
    "μm": ("length", "um"),
    "micron": ("length", "um"),
    "microns": ("length", "um"),
    "mm": ("length", "mm"),
    "m": ("length", "m"),
    "rpm": ("angular_speed", "rpm"),
    "radps": ("angular_speed", "rad/s"),
    "rad_s": ("angular_speed", "rad/s"),
    "rad/s": ("angular_speed", "rad/s"),
    "rads": ("angular_speed", "rad/s"),
    "hz": ("angular_speed", "Hz"),
    "knm": ("moment", "kN·m"),
    "kn·m": ("moment", "kN·m"),
    "kn.m": ("moment", "kN·m"),
    "kn*m": ("moment", "kN·m"),
    "kn_m": ("moment", "kN·m"),
    "kn-m": ("moment", "kN·m"),
    "n·m": ("moment", "N·m"),
    "n.m": ("moment", "N·m"),
    "n*m": ("moment", "N·m"),
    "n_m": ("moment", "N·m"),
    "n-m": ("moment", "N·m"),
    "kn": ("bearing_load", "kN"),
    "microstrain": ("bearing_load", "microstrain"),
    "ustrain": ("bearing_load", "microstrain"),
    "degc": ("temperature", "degC"),
    "°c": ("temperature", "degC"),
    "s": ("time", "s"),
    "sec": ("time", "s"),
    "ms": ("time", "ms"),
    "us": ("time", "us"),
    "min": ("time", "min"),
}
_UNIT_TOKENS_CASED: dict[str, tuple[str, str]] = {
    "Nm": ("moment", "N·m"),
    "N": ("bearing_load", "N"),
}
_SEPARATORS = "_ -.[(/"


def unit_from_name(name: str) -> tuple[str, str] | None:
    """The (quantity, unit) a channel name ends with, or None.

    ``"Torque_kNm"`` gives ``("moment", "kN·m")``, ``"LSS [rpm]"`` gives
    ``("angular_speed", "rpm")``, ``"Oil_degC"`` gives ``("temperature",
    "degC")``. Units are read only after a separator (``_``, space, ``-``,
    ``.``, ``[``, ``(``, ``/``), so ``"Speedometer"`` ends with no unit.

    Parameters
    ----------
    name : str
        A source channel's name.

    Returns
    -------
    (str, str) or None
        The quantity (a key of :data:`orbitsr.units.QUANTITIES`, ``"time"``,
        or ``"temperature"``) and the unit as the run-file contract spells it.
    """
    text = name.strip().rstrip(")]").rstrip()
    tokens = {**_UNIT_TOKENS_CASED, **_UNIT_TOKENS}
    for token in sorted(tokens, key=len, reverse=True):
        cased = token in _UNIT_TOKENS_CASED
        tail = text[-len(token) :] if len(text) > len(token) else ""
        if not tail or (tail != token if cased else tail.lower() != token):
            continue
        before = text[: -len(token)]
        if before and before[-1] in _SEPARATORS and before.rstrip(_SEPARATORS):
            return tokens[token]
    return None


def _toml_string(text: str) -> str:
    """``text`` as a TOML basic string (quotes, backslashes, control characters escaped)."""
    out = []
    for ch in text:
        code = ord(ch)
        if ch in '"\\':
            out.append("\\" + ch)
        elif code < 0x20 or code == 0x7F:
            short = {"\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}
            out.append(short.get(ch, f"\\u{code:04X}"))
        elif 0xD800 <= code <= 0xDFFF:  # a lone surrogate is no Unicode scalar value
            out.append("\\uFFFD")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _comment_text(text: str) -> str:
    """``text`` safe inside a TOML comment (one line, no control characters)."""
    return _toml_string(text)[1:-1]


def _tomlable(text: str) -> bool:
    """Whether ``text`` survives as a TOML string, so a map can name it."""
    return not any(0xD800 <= ord(ch) <= 0xDFFF for ch in text)


def _unit_entry(name: str, path: str) -> tuple[str, str]:
    """(``units = ...`` text, trailing comment) for column ``name`` mapped to ``path``."""
    quantity = QUANTITIES[CHANNELS[path].quantity]
    found = unit_from_name(name)
    if found is not None and found[0] == CHANNELS[path].quantity:
        return f", units = {_toml_string(found[1])}", ""
    spellings: dict[float | None, str] = {}
    for unit, factor in quantity.factors.items():
        spellings.setdefault(factor, unit)  # one spelling per unit: N·m, not also Nm
    listed = ", ".join(spellings.values())
    if found is None:
        why = f"CHECK: unit unknown: {quantity.default} assumed; a {quantity.name} is in {listed}"
    else:
        why = (
            f"CHECK: the name says {found[1]}, not a {quantity.name} unit; "
            f"{quantity.default} assumed; a {quantity.name} is in {listed}"
        )
    return f", units = {_toml_string(quantity.default)}", f"  # {why}"


def suggest_map(source: str | Path | SourceTable) -> str:
    """A starting map (TOML text) from the channel names of ``source``.

    Units are read from the names' suffixes (see :func:`unit_from_name`); a
    mapped channel whose unit cannot be read gets the contract's default unit
    and a ``# CHECK: unit unknown`` comment. The text is always valid TOML,
    whatever the channel names hold (quotes, backslashes, newlines).

    Parameters
    ----------
    source : str, path or SourceTable
        The rig's file (CSV/TSV, .mat, .tdms) or an opened table.

    Returns
    -------
    str
        The map, one ``[run]``, ``[gearbox]`` and ``[channels]`` table.
    """
    table = source if isinstance(source, SourceTable) else open_source(source)
    found: dict[str, str] = {}
    for name in table.channels:
        if not _tomlable(name):
            continue
        for path, pattern in _PATTERNS:
            if path not in found and re.search(pattern, name, re.IGNORECASE | re.DOTALL):
                found[path] = name
                break
    lines = [
        f"# map for {_comment_text(table.path.name)}: check every line, then "
        "orbitsr convert SOURCE -o run.h5 --map THIS",
        "[run]",
    ]
    if "time" in found:
        lines.append(f"time = {_toml_string(found['time'])}")
        time_unit = unit_from_name(found["time"])
        if time_unit is not None and time_unit[0] == "time" and time_unit[1] != "s":
            lines.append(f"time_units = {_toml_string(time_unit[1])}")
        elif time_unit is None:
            lines.append('time_units = "s"  # CHECK: unit unknown: s, ms, us or min')
    else:
        lines.append("sample_rate_hz = 100.0  # no time column recognised: set the rate")
    lines += [
        'source = "measured"',
        "",
        "[gearbox]  # the GRC's planetary stage; edit for yours",
        "ring_teeth = 99",
        "planet_teeth = 39",
        "sun_teeth = 21",
        "n_planets = 3",
        "pressure_angle_deg = 20.0",
        "",
        "[channels]",
    ]
    for path in _SUGGESTED:
        if path in found:
            units, comment = _unit_entry(found[path], path)
            lines.append(
                f"{_toml_string(path)} = {{ column = {_toml_string(found[path])}{units} }}"
                + comment
            )
        elif CHANNELS[path].required:
            lines.append(f'# "{path}" = {{ column = "?" }}  # required: no channel name matched')
    unmatched = [c for c in table.channels if c not in found.values()]
    if unmatched:
        lines.append(f"# not mapped: {_comment_text(', '.join(unmatched))}")
    return "\n".join(lines) + "\n"
