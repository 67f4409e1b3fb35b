# Reproduces the same fall survived: the vase of vase_drop.yaml dropped from the same 0.5 m, with
# a cement 5 times stiffer, lands in one piece.
#
# Same vase (264 cube atoms, 2000 kg/m^3, a shell 4.4 cm thick), same ground, friction, contact
# distance and time step; only the cement's stiffness differs (3e4 N/m instead of 6e3: peak
# cohesion 7.5 N a link instead of 1.5 N). The landing at 3.1 m/s at about 0.31 s breaks some
# cement links near the foot (324 of 8508 at dt = 1e-4 s) but no piece comes off: the vase
# squashes a little, bounces and stands.
#
# Measured (tests/test_mesh.py at dt = 1e-4 s and 5e-5 s): 1 fragment in every frame.
#
# f32 since the summed form of Verlet (issue 21; before it, this scene had to run in f64, see
# vase_drop.yaml). At dt = 1e-4 s: 1 fragment in f32 (331 cement links broken) and in f64 (324).
description: "the vase of vase_drop.yaml with a cement 5 times stiffer: it survives the 0.5 m drop in one piece"
scene:
  meshes:
    - shape: {type: vase, height: 0.2, radius: 0.075, foot_radius: 0.045, neck_radius: 0.035, lip_radius: 0.05}
      fill: shell
      thickness: 0.044         # m: about two atoms across the wall
      density: 2000            # kg/m^3: every atom weighs 2000 x (2.5 cm)^3 = 31 g
      position: [0.0, 0.0, 0.5]
      atom: {type: cube, mesh: 0.0125, stiffness: 5000, damping: 0.5, prestress: 0.01}
cement:
  stiffness: 30000          # N/m (vase_drop: 6000)
  damping: 0.2              # N*s/m
  peak_ratio: 1.02          # peak cohesion 3e4 * 0.02 * 1.25 cm = 7.5 N per link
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
