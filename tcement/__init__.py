"""tcement: physical construction and fracture of mass-spring objects (Luciani & Godard 1997)."""

__version__ = "0.1.0"

from .links import Buffer, Cement, ViscoElastic, ViscoElasticBuffer  # noqa: F401
from .builder import SceneBuilder  # noqa: F401
from .simulation import Simulation, SimulationBlowUp  # noqa: F401
from .stability import UnstableTimeStep  # noqa: F401
from .cement import Region  # noqa: F401
from .environment import DryFriction  # noqa: F401
from . import atoms  # noqa: F401
from .config import load_config  # noqa: F401,E402
from .scenes import build_scene  # noqa: F401,E402
