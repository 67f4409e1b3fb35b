# Reproduces a fall that breaks an object made from a mesh: a vase made by code, dropped from
# 0.5 m onto the ground, shatters.
#
# The vase is a surface of revolution of a smooth outline (tcement.mesh.vase: foot, belly, neck,
# lip; open at the mouth), filled as a shell 4.4 cm thick, i.e. a wall about two atoms thick, of
# 264 cube atoms (8 masses each, 2.5 cm lattice pitch) weighing 2000 kg/m^3 (fired clay). Its
# foot starts 0.5 m above the ground; it lands at about 0.31 s at 3.1 m/s. The cement binds
# facing masses and the diagonals across each joint, so the wall resists shear; it is ductile
# (cohesion up to 30 % stretch) and weak (peak 1.5 N a link). The landing squashes the belly,
# the wall tears, pieces fly off and the rest breaks up on the ground.
#
# Measured (tests/test_mesh.py at dt = 1e-4 s and 5e-5 s): one piece until it lands, more than
# 5 fragments 0.1 s after. At dt = 1e-4 s, at the end: 24 fragments in f32 (3102 of 8508 cement
# links broken), 25 in f64 (3083): two large pieces of the wall and many shards; the count of
# shards is a chaotic detail that moves between precisions and time steps.
#
# f32 since the summed form of Verlet (issue 21): in the textbook form a step's gravity, T^2 g,
# was about the rounding step of an f32 height of 0.5 m, and the vase fell 20 % too fast at T and
# not at all at T/2, so this scene had to run in f64; f32 now runs it about 3x faster here.
description: "open vase of 264 cube atoms (a shell), dropped from 0.5 m onto the ground: it shatters"
scene:
  meshes:
    - shape: {type: vase, height: 0.2, radius: 0.075, foot_radius: 0.045, neck_radius: 0.035, lip_radius: 0.05}
      fill: shell
      thickness: 0.044         # m: about two atoms across the wall
      density: 2000            # kg/m^3: every atom weighs 2000 x (2.5 cm)^3 = 31 g
      position: [0.0, 0.0, 0.5]
      atom: {type: cube, mesh: 0.0125, stiffness: 5000, damping: 0.5, prestress: 0.01}
cement:
  stiffness: 6000           # N/m
  damping: 0.2              # N*s/m
  peak_ratio: 1.02          # peak cohesion 6000 * 0.02 * 1.25 cm = 1.5 N per link
  break_ratio: 1.30
  free_ratio: 1.35
  contact_distance: 0.0181   # m, 1.45 mesh: facing masses and the diagonals across each joint, so that
                            # a joint resists shear as well as tension
environment:
  ground: {stiffness: 20000, damping: 2.0}
  friction: {static: 0.6, kinetic: 0.5}
  collisions: {stiffness: 5000, damping: 0.2}
simulation:
  dt: 1.0e-4
  duration: 1.0
  steps_per_launch: 9
  precision: f32
output:
  fps: 25
  resolution: [960, 540]
  camera: {direction: [0.6, -0.8, 0.11], fov: 45}   # framed automatically from this side
  style: lines
