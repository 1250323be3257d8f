"""JSON documents as orbitsr writes them: plain, finite, written atomically."""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from orbitsr.io.atomic import write_text_atomic

__all__ = ["dump_json", "plain"]


def plain(obj: Any) -> Any:
    """Python scalars and containers only; NaN and Inf become None (JSON has neither).

    Complex numbers become ``{"amplitude", "phase_rad"}``.
    """
    if isinstance(obj, np.generic):
        return plain(obj.item())
    if isinstance(obj, complex):
        return {"amplitude": abs(obj), "phase_rad": math.atan2(obj.imag, obj.real)}
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [plain(v) for v in obj]
    return obj


def dump_json(doc: Any, path: str | os.PathLike[str] | None = None) -> str:
    """The indented JSON text of ``doc``; also written atomically to ``path`` if given."""
    text = json.dumps(plain(doc), indent=2, allow_nan=False) + "\n"
    if path is not None:
        write_text_atomic(path, text)
    return text
