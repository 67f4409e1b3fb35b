"""Headless run of ``tcement run`` (package: loop.py runs it, outcome.py measures it, outputs.py
writes its folder and checkpoints, rendering.py draws it, schedule.py says when its frames come,
scene.py runs a scene built in Python through the same loop: :func:`run_scene`): build the scene
(construction stage),
step it frame by frame, measure, optionally render, and write the outputs of one run into a
folder::

    metrics.csv           one row per frame (t since release, energies, broken links, fragments, ...)
    breaks.csv            the break log (every cement link that reached zone 4)
    summary.json          counts, timings, the camera of every frame and the outcome measures below
    config.resolved.yaml  the validated config with every default, the tcement version and seed
    frames/, <name>.mp4   when tcement.render is available and Vulkan works (optional)
    plots/*.png           from the metrics, when matplotlib is there

    state_final.npz       the full final state (see Simulation.get_state) plus float64 positions
    checkpoint/           while running (every ``output.checkpoint_every`` frames): the state of
                          the run so far, for ``tcement run --resume DIR``; removed at a good end

All times in the outputs are seconds since the release (the end of the construction stage,
``t_release`` in the summary). Every file is written under a temporary name and renamed.

Run facts (summary.json), besides the counts and timings: ``stepping`` (``steps`` stepped by this
process, ``time_s`` spent in the steps alone, ``steps_per_s`` their rate; the frame loop also
measures, renders and writes), ``fps`` (simulated frames per second), ``playback_fps`` (of the
video) and ``slow_motion`` (fps / playback_fps), ``resolution``, ``style``, ``color_by``, and
``camera``: one entry per frame, ``{"position", "lookat", "up", "fov_deg"}`` (m, degrees: the
vertical field of view for ``resolution``), the camera each frame is drawn with (recorded also when
nothing is drawn).

Outcome measures (summary.json):

* ``t_impact``: when the pendulum's bob first touches an atom (probed every 1 ms; null without
  pendulum or contact).
* ``fragments_after_impact``: fragments ``impact_window_s`` (0.1 s) after ``t_impact``, once the
  impact has done its work; ``t_first_landing``: when a detached part first touches the ground.
* ``landings``: for every final fragment not attached to a support (the ceiling): ``t_land`` (first
  frame after the impact where its own masses touch the ground while they did not at the frame
  before), ``t_rest`` (first frame after ``t_land`` where the fastest of its masses is slower than
  ``REST_SPEED``), ``rest_delay = t_rest - t_land``, ``on_ground_at_impact`` (a wall standing on
  the ground), ``reached_ground``, ``on_ground_end``, ``at_rest_end`` and ``speed_end``.
* ``all_detached_landed``: every final fragment not attached to a support has reached the ground;
  ``t_all_landed`` the last landing; ``max_rest_delay`` the largest ``rest_delay`` (null if one
  never came to rest).
* ``main_yaw_deg``, ``main_slide_m``, ``main_height_m``: rotation about the vertical axis (best fit,
  degrees), horizontal displacement of the centroid and vertical extent of the largest fragment
  (its masses compared with their positions at the release).
* ``foundation_max_displacement_m``: the largest displacement of a mass of a fastened atom.
"""

from .loop import RunInterrupted, resume, run
from .scene import run_scene, scene_info
from .outcome import IMPACT_WINDOW, METRIC_COLUMNS, REST_SPEED, Tracker
from .outputs import (CHECKPOINT_DIR, CHECKPOINT_FILE, CHECKPOINT_VERSION, OUTPUT_NAMES, RUN_DEPENDENT_KEYS,
                      NoCheckpoint, OutputExists, load_checkpoint, prepare_output, save_checkpoint_files)
from .rendering import picture_of
from .schedule import frame_schedule, frames_until, steps_per_frame

__all__ = ["run", "resume", "run_scene", "scene_info", "OutputExists", "NoCheckpoint", "RunInterrupted", "prepare_output", "Tracker",
           "load_checkpoint", "save_checkpoint_files", "REST_SPEED", "IMPACT_WINDOW", "METRIC_COLUMNS",
           "RUN_DEPENDENT_KEYS", "OUTPUT_NAMES", "CHECKPOINT_DIR", "CHECKPOINT_FILE", "CHECKPOINT_VERSION",
           "picture_of", "frame_schedule", "frames_until", "steps_per_frame"]
