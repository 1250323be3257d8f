"""orbitsr: rediscover the equations of a floating sun gear from measurements.

The notebook API::

    import orbitsr
    run = orbitsr.open_run("run.h5")
    kin = orbitsr.Kinematics.from_run(run)
    kin.table()
    result = orbitsr.discover(run)
    result.equations_

The names below are imported on first use, so ``import orbitsr`` (and every
``orbitsr --help``) stays fast: sympy, scipy and pandas load only when a
discovery needs them.
"""

# No ``from __future__ import annotations``: it would import __future__ before the
# handler below (this module's annotations are valid at run time on Python 3.11).
import os
import signal
import sys


def _quiet_interrupt(signum: int, frame: object) -> None:
    os.write(2, b"Interrupted\n")
    os._exit(130)


# When this process is the orbitsr program (its console script, or python -m
# orbitsr.cli), Ctrl-C and SIGTERM exit 130 without a traceback from here on:
# before anything else loads, so that an interrupt during start-up (logging,
# typing, click ... take a while on a loaded machine) is not a KeyboardInterrupt
# traceback. Nothing changes for a notebook or any other program that imports
# orbitsr. orbitsr.cli.run() then installs the commands' own handler.
_argv = list(getattr(sys, "orig_argv", ()))
if os.path.basename(sys.argv[0] if sys.argv else "") == "orbitsr" or (
    "-m" in _argv[:-1] and _argv[_argv.index("-m") + 1] == "orbitsr.cli"
):
    for _sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_sig, _quiet_interrupt)

import importlib  # noqa: E402  (after the handler: these take time)
import logging  # noqa: E402
from typing import TYPE_CHECKING, Any  # noqa: E402

__version__ = "0.1.0"

# A silent library: without this, Python's last-resort handler prints warnings
# (e.g. a dynamic step that needed many Newton iterations) to stderr.
logging.getLogger(__name__).addHandler(logging.NullHandler())

# public name -> the module that defines it.  No module shares a public name,
# so importing a submodule never replaces the function of the same name.
_LAZY = {
    "Discovery": "orbitsr.discovery",
    "discover": "orbitsr.discovery",
    "compare": "orbitsr.comparison",
    "describe": "orbitsr.description",
    "gap": "orbitsr.diagnose",
    "laws": "orbitsr.law",
    "load_share": "orbitsr.loadshare",
    "open_run": "orbitsr.io",
    "write_run": "orbitsr.io",
    "Kinematics": "orbitsr.kinematics",
    "Gearbox": "orbitsr.run",
    "Run": "orbitsr.run",
    "GearboxError": "orbitsr.exceptions",
    "KinematicsError": "orbitsr.exceptions",
    "OrbitsrError": "orbitsr.exceptions",
    "RunFileError": "orbitsr.exceptions",
}

__all__ = [
    "Discovery",
    "Gearbox",
    "GearboxError",
    "Kinematics",
    "KinematicsError",
    "OrbitsrError",
    "Run",
    "RunFileError",
    "__version__",
    "compare",
    "describe",
    "discover",
    "gap",
    "laws",
    "load_share",
    "open_run",
    "write_run",
]

if TYPE_CHECKING:
    from orbitsr.comparison import compare
    from orbitsr.description import describe
    from orbitsr.diagnose import gap
    from orbitsr.discovery import Discovery, discover
    from orbitsr.exceptions import GearboxError, KinematicsError, OrbitsrError, RunFileError
    from orbitsr.io import open_run, write_run
    from orbitsr.kinematics import Kinematics
    from orbitsr.law import laws
    from orbitsr.loadshare import load_share
    from orbitsr.run import Gearbox, Run


def __getattr__(name: str) -> Any:
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'orbitsr' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
