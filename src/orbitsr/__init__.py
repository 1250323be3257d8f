"""orbitsr: rediscover the equations of a floating sun gear from measurements.

The notebook API::

    import orbitsr
    run = orbitsr.open_run("run.h5")
    kin = orbitsr.Kinematics.from_run(run)
    kin.table()
    result = orbitsr.discover(run)
    result.equations_
"""

import logging

from orbitsr.compare import compare
from orbitsr.describe import describe
from orbitsr.discover import Discovery, discover
from orbitsr.exceptions import GearboxError, KinematicsError, OrbitsrError, RunFileError
from orbitsr.io import open_run, write_run
from orbitsr.kinematics import Kinematics
from orbitsr.loadshare import load_share
from orbitsr.run import Gearbox, Run

__version__ = "0.1.0"

# A silent library: without this, Python's last-resort handler prints warnings
# (e.g. a dynamic step that needed many Newton iterations) to stderr.
logging.getLogger(__name__).addHandler(logging.NullHandler())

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
    "load_share",
    "open_run",
    "write_run",
]
