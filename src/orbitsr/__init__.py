"""orbitsr: rediscover the equations of a floating sun gear from measurements.

The notebook API::

    import orbitsr
    run = orbitsr.open_run("run.h5")
    kin = orbitsr.Kinematics.from_run(run)
    kin.table()
    result = orbitsr.discover(run)
    result.equations_
"""

from orbitsr.compare import compare
from orbitsr.describe import describe
from orbitsr.discover import Discovery, discover
from orbitsr.exceptions import GearboxError, KinematicsError, OrbitsrError, RunFileError
from orbitsr.io import open_run, write_run
from orbitsr.kinematics import Kinematics
from orbitsr.loadshare import load_share
from orbitsr.run import Gearbox, Run

__version__ = "0.1.0"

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
