# Reproduces Luciani & Godard 1997, fig. 9: a free-standing wall of 30 auto-pilable triple hexagonal
# atoms on a frictionless ground; after the impact the blocks slide and the wall turns.
# -- 1563 masses: 30 x 52 + the ground mass + the pendulum's pivot and bob.
#
# 5 rows of 6 hex_triple blocks laid end to end along y on one hcp lattice, each row nested in the
# keys of the one below and shifted by two hexagons (a running bond). The wall first settles on
# the frictionless ground under gravity, then the cement sets (the paper's construction stage).
# The pendulum hits the wall near one end at mid-height: blocks near the impact come off and the
# rest of the wall slides away on the ground, turning about the vertical axis.
#
# Measured (tests/test_scenes.py): the main fragment has turned by >= 5 degrees about z and slid on
# the ground, at dt = 1.5e-4 s and dt = 7.5e-5 s.
description: "hexa wall: 30 hex_triple blocks, not fastened, no friction: slides and rotates after the impact"
scene:
  walls:
    - atom: {type: hex_triple, mesh: 0.02, mass: 0.01, stiffness: 20000, damping: 1.0, prestress: 0.01}
      rows: 5
      per_row: 6
      position: [0.0, 0.0, 0.0099]   # lowest masses resting on the ground (contact radius 1 cm)
cement:
  stiffness: 10000
  damping: 0.5
  peak_ratio: 1.05
  break_ratio: 1.30
  free_ratio: 1.35
  repulsion_stiffness: 200
  contact_distance: 0.021
environment:
  medium_damping: 1.0e-4
  ground: {stiffness: 20000, damping: 5.0}
  friction: null                 # no dry friction: the blocks slide
  pendulum:
    pivot: [-0.046, 0.035, 0.458]    # bob's lowest point: middle of the first block of row 2
    length: 0.30
    bob_mass: 5.0
    bob_radius: 0.02
    angle: 45
    direction: x
  collisions: {stiffness: 10000, damping: 0.5}
simulation:
  dt: 1.5e-4
  duration: 1.0
  settle_time: 0.05
  settle_damping: 0.5
  steps_per_launch: 3
output:
  fps: 25
  camera: {direction: [-1.0, -0.71, 0.41], fov: 40}   # framed automatically from this side
