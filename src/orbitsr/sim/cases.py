"""Simulation cases are data: tables in ``cases.toml``, read into :class:`Case`.

A table may ``extends`` another; its own tables are merged over the parent's,
key by key. Every key is checked against the parameters it sets, so a typo in
a case file is an error that names the case, the key and the nearest spelling.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import tomllib
from importlib import resources
from typing import Any

from orbitsr.exceptions import CaseError, did_you_mean
from orbitsr.io.tomlfile import read_toml
from orbitsr.sim.checks import check_fields, check_top
from orbitsr.sim.dynamic.params import DynamicSpec
from orbitsr.sim.model import Case, GearboxSpec, Operating, Sensors, StageSpec
from orbitsr.sim.sources import SOURCES
from orbitsr.sim.structure import Structure

__all__ = ["CaseError", "SimCase", "case_table", "list_cases", "load_case"]


@dataclasses.dataclass
class SimCase(Case):
    """A :class:`~orbitsr.sim.model.Case` with the ``[dynamic]`` table.

    The quasi-static model ignores ``dynamic``; the dynamic model reads it
    (:class:`~orbitsr.sim.dynamic.params.DynamicSpec`), so every case runs at
    either fidelity.
    """

    dynamic: DynamicSpec = dataclasses.field(default_factory=DynamicSpec)


_SECTIONS: dict[str, type] = {
    "gearbox": GearboxSpec,
    "operating": Operating,
    "sensors": Sensors,
    "stage": StageSpec,
    "structure": Structure,
    "dynamic": DynamicSpec,
}
_TOP = {"extends", "description", "source", "test_case", "seconds", "seed", "sources"}


def _builtin() -> dict[str, Any]:
    text = resources.files("orbitsr.sim").joinpath("cases.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def case_table(name: str, tables: dict[str, Any] | None = None) -> dict[str, Any]:
    """The fully merged table of case ``name`` (its ``extends`` chain resolved)."""
    tables = _builtin() if tables is None else tables
    chain: list[str] = []
    current: str | None = name
    merged: dict[str, Any] = {}
    while current is not None:
        if current not in tables:
            raise CaseError(
                f"unknown simulation case '{current}'"
                + (f" (extended by '{chain[-1]}')" if chain else "")
                + "; `orbitsr synth --list` shows them."
                + did_you_mean(current, tables)
            )
        if current in chain:
            raise CaseError(f"case '{name}': 'extends' loops through {' -> '.join(chain)}")
        chain.append(current)
        merged = _merge(tables[current], merged)
        current = tables[current].get("extends")
    merged.pop("extends", None)
    return merged


def _build(cls: type, values: dict[str, Any], where: str) -> Any:
    if not isinstance(values, dict):
        raise CaseError(f"{where} is {values!r}: expected a table of parameters")
    names = {f.name for f in dataclasses.fields(cls)}
    for key in values:
        if key not in names:
            raise CaseError(
                f"{where}: unknown parameter '{key}'; known: {', '.join(sorted(names))}."
                + did_you_mean(key, names)
            )
    check_fields(cls, values, where)
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise CaseError(f"{where}: {exc}") from exc


def _case(name: str, table: dict[str, Any]) -> Case:
    for key in table:
        if key not in _TOP and key not in _SECTIONS:
            known = sorted(_TOP | set(_SECTIONS))
            raise CaseError(
                f"case '{name}': unknown key '{key}'; known: {', '.join(known)}."
                + did_you_mean(key, known)
            )
    check_top(name, table)
    kwargs: dict[str, Any] = {
        k: table[k]
        for k in ("description", "source", "test_case", "seconds", "seed")
        if k in table
    }
    for section, cls in _SECTIONS.items():
        kwargs[section] = _build(cls, table.get(section, {}), f"case '{name}' [{section}]")
    sources = {}
    listed = table.get("sources", {})
    if not isinstance(listed, dict):
        raise CaseError(f"case '{name}': sources is {listed!r}: expected a table of sources")
    for src_name, params in listed.items():
        if src_name not in SOURCES:
            raise CaseError(
                f"case '{name}': unknown error source '{src_name}'; known: "
                f"{', '.join(SOURCES)}." + did_you_mean(src_name, SOURCES)
            )
        sources[src_name] = _build(
            SOURCES[src_name], params, f"case '{name}' [sources.{src_name}]"
        )
    return SimCase(name=name, sources=sources, **kwargs)


def load_case(name: str, path: str | os.PathLike[str] | None = None) -> Case:
    """Read case ``name`` from the built-in cases, or from a TOML file ``path``.

    A user file may extend the built-in cases (``extends = "grc-rated"``).
    """
    tables = _builtin()
    if path is not None:
        user = read_toml(path, "a TOML case file", CaseError)
        for key, value in user.items():
            if not isinstance(value, dict):
                raise CaseError(
                    f"{path}: {key} = {value!r} is not a table: a case file holds one "
                    f"[case-name] table per case"
                )
        tables = {**tables, **user}
    return _case(name, case_table(name, tables))


def list_cases() -> dict[str, str]:
    """Built-in case names and their one-line descriptions."""
    tables = _builtin()
    return {name: case_table(name, tables).get("description", "") for name in tables}
