# Reproduces Luciani & Godard 1997, fig. 8: the hit frees one element and the column splits in three;
# on the ground some parts break again while others stay whole.
#
# The column of column_breaks_in_three.yaml hit by the same pendulum, with a cement of the same
# peak cohesion (4 N per link) but brittle: cohesion ends at 6 % stretch instead of 30 %. The hit
# punches the middle block out (3 parts: the lower three blocks, the ejected block, the upper
# three blocks still hanging from the ceiling). The lower part drops 1 cm onto the ground, topples,
# and breaks apart when it hits the ground; the ejected block (one unbreakable atom) and the
# hanging part stay whole.
#
# Measured (tests/test_scenes.py): 3 fragments right after the impact, more than 3 once the lower
# part has hit the ground, at dt = 1e-4 s and dt = 5e-5 s.
description: "column of 7 hex_triple blocks, weak (brittle) cement: 3 parts at impact, some break further on the ground"
scene:
  columns:
    - atom: {type: hex_triple, mesh: 0.02, mass: 0.01, stiffness: 20000, damping: 1.0, prestress: 0.01}
      count: 7
      position: [0.0, 0.0, 0.02]   # lowest masses 1 cm above the ground (their contact radius is 1 cm)
      ceiling: true
cement:
  stiffness: 10000          # N/m
  damping: 0.5              # N*s/m
  peak_ratio: 1.02          # peak cohesion 1e4 * 0.02 * 2 cm = 4 N per link
  break_ratio: 1.06         # brittle: cohesion down to zero at 6 % stretch
  free_ratio: 1.09
  repulsion_stiffness: 200
  contact_distance: 0.021   # m: masses of different atoms closer than 1.05 mesh are cemented
  ceiling: &capital {stiffness: 20000, peak_ratio: 1.10, break_ratio: 1.30, free_ratio: 1.35, repulsion_stiffness: 400}
  regions:
    - {groups: [column0.atom5, column0.atom6], <<: *capital}
environment:
  gravity: [0.0, 0.0, -9.81]
  medium_damping: 1.0e-4
  ground: {stiffness: 20000, damping: 5.0}
  friction: {static: 0.6, kinetic: 0.5}
  pendulum:
    pivot: [-0.046, 0.03464, 0.532]   # the bob's lowest point is level with the middle of atom 3
    length: 0.30
    bob_mass: 5.0
    bob_radius: 0.02
    angle: 45
    direction: x
  collisions: {stiffness: 10000, damping: 0.5}
simulation:
  dt: 1.0e-4
  duration: 0.9
  steps_per_launch: 3
  precision: f32
  arch: cpu
  seed: 0
output:
  fps: 25
  resolution: [1280, 720]
  camera: {direction: [-0.64, -0.74, 0.2], fov: 35}   # framed automatically from this side
  style: lines
