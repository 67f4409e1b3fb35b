# Reproduces Luciani & Godard 1997, fig. 7: the pendulum's hit splits the column into three parts,
# and none of them breaks further when it lands.
#
# A column of 7 triple auto-piled hexagonal blocks (hex_triple, 52 masses each), each row nested
# in the keys of the one below, hangs 1 cm above the ground from an invisible ceiling block. A
# heavy pendulum (5 kg bob) swinging along x hits the middle block (atom 3) on its thin side.
# The hit punches that block out: the cement above and below it fails, leaving three parts --
# the lower three blocks, which drop 1 cm onto the ground, the ejected block, which flies and
# lands, and the upper three blocks, still hanging from the ceiling. This cement is as strong as
# the weak column's (same peak force) but ductile (it keeps cohesion up to 30 % stretch), so the
# lower part stays whole when it lands and topples over: 3 fragments to the end.
#
# The column's "capital" (the joint to the ceiling and the one below it) is reinforced in all
# three column configs, as the paper's conclusion allows (a region is weakened or
# reinforced by changing some of its cement links): without it the upper part, kicked by the ejected
# block, comes off the ceiling and breaks on landing for some time steps.
#
# Measured (tests/test_scenes.py): 3 fragments once the block is punched out and after every
# falling part has landed, at dt = 1e-4 s and dt = 5e-5 s.
description: "column of 7 hex_triple blocks, medium (ductile) cement: breaks into 3 parts at impact, each stays whole"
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
  break_ratio: 1.30         # ductile: cohesion down to zero at 30 % stretch
  free_ratio: 1.35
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
