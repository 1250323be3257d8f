"""Runs given twice, recognised by their content: a gap diagnosis must not test on its training.

``gap --heldout A B`` where (A, B) is the training pair (or a copy of it)
reports the training fit as a held-out shrink; a ``--train`` pair that
repeats the main pair counts one operating point twice. Runs are compared by
a digest of their ``/sun`` samples, so a copy under another name is caught too.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

import numpy as np

from orbitsr.exceptions import GapError
from orbitsr.run import Run

__all__ = ["refuse_repeated_pairs", "sun_digest"]


def sun_digest(run: Run) -> str:
    """A digest of the run's ``/sun/y`` and ``/sun/z`` samples (NaN dropouts included)."""
    digest = hashlib.blake2b(digest_size=16)
    for key in ("/sun/y", "/sun/z"):
        channel = run.data.get(key)
        if channel is not None:
            digest.update(np.ascontiguousarray(channel, dtype=np.float64).tobytes())
    return digest.hexdigest()


def refuse_repeated_pairs(
    pair: tuple[Run, Run],
    heldout: Sequence[tuple[Run, Run]] = (),
    train: Sequence[tuple[Run, Run]] = (),
) -> None:
    """Refuse a (measured, simulated) pair that appears twice among the gap's pairs.

    Parameters
    ----------
    pair : (Run, Run)
        The main training pair.
    heldout, train : sequences of (Run, Run)
        ``--heldout`` and ``--train`` pairs.

    Raises
    ------
    GapError
        Naming the repeated pair and where it was given first.
    """
    roles = [("the training pair", pair)]
    roles += [(f"--train pair {k + 1}", p) for k, p in enumerate(train)]
    roles += [(f"--heldout pair {k + 1}", p) for k, p in enumerate(heldout)]
    seen: dict[tuple[str, str], str] = {}
    for role, (measured, simulated) in roles:
        key = (sun_digest(measured), sun_digest(simulated))
        if key in seen:
            first = seen[key]
            held = role.startswith("--heldout") and not first.startswith("--heldout")
            why = (
                "a held-out pair must be one the diagnosis was not fitted to, or its "
                "shrink is the training fit"
                if held
                else "one operating point would count twice"
            )
            raise GapError(
                f"{role} ({measured.name}, {simulated.name}) holds the same /sun samples as "
                f"{first}: {why}. Give a pair from another operating point, or leave it out"
            )
        seen[key] = f"{role} ({measured.name}, {simulated.name})"
