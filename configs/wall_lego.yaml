# Reproduces Luciani & Godard 1997, fig. 10: a wall of 24 lego atoms, lower row fastened like
# foundations, on a ground with dry friction; falling blocks stop soon after they land.
# -- 1275 masses: 24 x 53 + the ground
# mass + the pendulum's pivot and bob.
#
# 4 rows of 6 lego bricks in a running bond (studs in the hollows of the brick above), the bottom
# face of the lower row held fixed (the foundations). The wall settles under gravity, then the
# cement sets. A lighter pendulum (1.5 kg) hits the top row at the joint between two bricks and
# knocks two or three bricks off; they fall behind the wall onto a ground with dry friction
# (static 0.9, kinetic 0.8) and a well damped bumper, and stop.
#
# Measured (tests/test_scenes.py): the lower row does not move (its masses stay within 3 mm), and
# every fragment that lands comes to rest (all its masses slower than 1 cm/s) within 1 s of
# landing, at dt = 1.25e-4 s and dt = 6.25e-5 s (0.4 - 0.7 s). Not luck-proof: a brick that
# lands on an edge can rock slowly, and at dt = 8e-5 s one took 1.0 s.
description: "lego wall: 24 lego bricks, lower row fastened, dry friction: falling bricks stop quickly"
scene:
  walls:
    - atom: {type: lego, mesh: 0.02, mass: 0.01, stiffness: 20000, damping: 1.0, prestress: 0.01}
      rows: 4
      per_row: 6
      position: [0.0, 0.0, 0.0099]
cement:
  stiffness: 10000
  damping: 0.5
  peak_ratio: 1.02
  break_ratio: 1.06
  free_ratio: 1.09
  repulsion_stiffness: 200
  contact_distance: 0.021
environment:
  medium_damping: 1.0e-4
  ground: {stiffness: 2000, damping: 30.0}   # soft, well damped bumper: landing bricks do not bounce
  friction: {static: 0.9, kinetic: 0.8}
  foundations: {groups: [wall0.row0], anchor: bottom}
  pendulum:
    pivot: [0.33, -0.04, 0.535]      # bob's lowest point: 1 cm before the top row, at a joint
    length: 0.30
    bob_mass: 1.5
    bob_radius: 0.02
    angle: 45
    direction: y
  collisions: {stiffness: 10000, damping: 0.5}
simulation:
  dt: 1.25e-4
  duration: 2.0
  settle_time: 0.05
  settle_damping: 0.5
  steps_per_launch: 3
output:
  fps: 25
  camera: {direction: [0.0, -1.32, 0.38], fov: 40}   # framed automatically from this side
