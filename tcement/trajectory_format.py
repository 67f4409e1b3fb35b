"""The file format of ``trajectory.h5``, declared once: the writer (:mod:`tcement.run.trajectory`)
and the exporters' reader (:mod:`tcement.export.source`) both read these names. Imports
numpy only (the exporters run without Taichi).

Layout (version 1; lengths m, times s, masses kg; z up). N masses, A atoms, L links, F frames::

    /                  attrs: format "tcement-trajectory", version, name, tcement_version, fps,
                       dt, steps_per_frame, t_release, n_frames (frames on disk), complete
                       (the run ended and closed the file), up_axis "z", units
    /masses/mass           (N,)  float64  kg
    /masses/atom           (N,)  int32    atom id of each mass
    /masses/fixed          (N,)  uint8    1: a fixed mass (support, pivot, the ground's)
    /masses/hidden         (N,)  uint8    1: not drawn (the ground's mass under the plane)
    /masses/contact_radius (N,)  float64  m (0 without collisions)
    /masses/rest_position  (N,3) float64  m, where the builder placed them (atoms' rest shape)
    /atoms/id              (A,)  int32    sorted atom ids; the columns of /frames/fragment
    /atoms/name            (A,)  str      catalogue name ("hexa", "ground", "pendulum bob", ...)
    /atoms/support         (A,)  uint8    1: in no fragment (environment, all masses fixed)
    /links/pairs           (L,2) int32    mass indices
    /links/type            (L,)  int8     0 visco-elastic, 1 buffer, 2 visco-elastic buffer, 3 cement
                                          (attr "names": JSON list of the names)
    /links/level           (L,)  int32    cement level (0: not cement)
    /links/rest, d_break, d_free (L,) float64 m: rest length and the cement's break and free distances
    /links/break_step      (L,)  int64    step at which a cement link broke, -1 while intact
                                          (filled in as links break)
    /frames/time           (F,)  float64  s since the release (as metrics.csv)
    /frames/step           (F,)  int64    simulation step count at the frame
    /frames/positions      (F,N,3) float32 m   (chunked one frame a chunk, gzip + shuffle)
    /frames/velocities     (F,N,3) float32 m/s (backward difference over the last step)
    /frames/fragment       (F,A) int32    fragment of each atom at the frame (fragments numbered 0..
                                          in order of their lowest atom id, as summary.json); -1:
                                          a support atom
    /frames/damage         (F,L) float32  fatigue damage of each link at the frame, 0 to 1 (zeros
                                          without fatigue; absent in files of earlier tcement)
    /environment           attrs: ground_height (m; absent without ground), ground_radius (m, -1:
                           each mass's contact radius), pendulum_pivot, pendulum_bob (mass
                           indices, -1 without pendulum), bob_radius (m)
"""

import numpy as np

TRAJECTORY_FILE = "trajectory.h5"
TRAJECTORY_FORMAT = "tcement-trajectory"
TRAJECTORY_VERSION = 1
#: The per-frame datasets, grown together one row a frame: name -> (dtype, the shape of one
#: row from (N masses, A atoms, L links), compressed). The docstring above says what each holds.
FRAME_LAYOUT = {
    "time": (np.float64, lambda n, a, l: (), False),
    "step": (np.int64, lambda n, a, l: (), False),
    "positions": (np.float32, lambda n, a, l: (n, 3), True),
    "velocities": (np.float32, lambda n, a, l: (n, 3), True),
    "fragment": (np.int32, lambda n, a, l: (a,), True),
    "damage": (np.float32, lambda n, a, l: (l,), True),
}
FRAME_DATASETS = tuple(FRAME_LAYOUT)
#: Frame datasets that files of earlier tcement (same version) may lack; readers treat them
#: as absent, every other one of :data:`FRAME_DATASETS` must be there.
LATER_FRAME_DATASETS = ("damage",)
REQUIRED_FRAME_DATASETS = tuple(nm for nm in FRAME_DATASETS if nm not in LATER_FRAME_DATASETS)
