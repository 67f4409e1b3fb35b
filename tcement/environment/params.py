"""Parameters of the environment (numpy only, no Taichi): the ground plane and its dry friction,
and the contact law between atoms. The builder and the config validation use these; the device
side lives in :mod:`.ground` and :mod:`.contacts`."""

from dataclasses import dataclass

import numpy as np

MAX_NEIGHBOURS = 32  # initial length of a mass's neighbour list (grows on overflow)
KISSING = 12  # worst-case simultaneous contacts per mass counted in the stability bound


@dataclass(frozen=True)
class DryFriction:
    """Dry friction coefficients (dimensionless): stick below ``static`` * N, slide with ``kinetic`` * N."""

    static: float = 0.6
    kinetic: float = 0.5

    def __post_init__(self):
        for name in ("static", "kinetic"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                raise ValueError(f"DryFriction.{name} must be a finite number >= 0, got {v!r}")
        if self.kinetic > self.static:
            raise ValueError(f"DryFriction: kinetic ({self.kinetic}) must not exceed static ({self.static})")


class Ground:
    """Ground plane parameters: height m, stiffness N/m, damping N*s/m, friction, radius m."""

    def __init__(self, height=0.0, stiffness=1e4, damping=1.0, friction=None, radius=None):
        for name, v in (("height", height), ("stiffness", stiffness), ("damping", damping)):
            if not isinstance(v, (int, float)) or not np.isfinite(v):
                raise ValueError(f"ground {name} must be a finite number, got {v!r}")
        if stiffness <= 0 or damping < 0:
            raise ValueError(f"ground stiffness must be > 0 and damping >= 0, got {stiffness!r}, {damping!r}")
        if friction is not None and not isinstance(friction, DryFriction):
            raise ValueError("ground friction must be tc.DryFriction(...) or None")
        if radius is not None and (not np.isfinite(radius) or radius < 0):
            raise ValueError(f"ground radius must be >= 0 m, got {radius!r}")
        self.height = float(height)
        self.stiffness = float(stiffness)
        self.damping = float(damping)
        self.friction = friction
        self.radius = radius
        self.mass_id = -1

    def stiffness_bound(self, builder):
        n = builder.mass_count
        return np.full(n, self.stiffness), np.full(n, self.damping)


class Collisions:
    """Contact parameters: a (visco-elastic) buffer law, default radius m, skin m, capacity."""

    def __init__(self, params, radius=None, skin=None, cell_capacity=32, broad_phase="grid"):
        if broad_phase not in ("grid", "brute"):
            raise ValueError(f"broad_phase must be 'grid' or 'brute' (O(N^2), for tests), got {broad_phase!r}")
        self.broad_phase = broad_phase
        self.params = params
        self.stiffness = float(np.asarray(params.stiffness))
        self.damping = float(np.asarray(getattr(params, "damping", 0.0)))
        r = 0.5 * float(np.asarray(params.threshold)) if radius is None else float(radius)
        if not np.isfinite(r) or r <= 0:
            raise ValueError(f"collision radius must be > 0 m, got {radius!r}")
        self.radius = r
        self.skin = r if skin is None else float(skin)
        if not np.isfinite(self.skin) or self.skin <= 0:
            raise ValueError(f"collision skin must be > 0 m, got {skin!r}")
        if int(cell_capacity) < 4:
            raise ValueError("cell_capacity must be >= 4")
        self.cell_capacity = int(cell_capacity)

    def stiffness_bound(self, builder):
        n = builder.mass_count
        return np.full(n, KISSING * self.stiffness), np.full(n, KISSING * self.damping)
