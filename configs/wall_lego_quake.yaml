# Reproduces the paper's lego wall (Luciani & Godard 1997, fig. 10: 24 lego atoms, lower row
# fastened, dry friction) on a shaking table, with cement that tires (tcement.Fatigue), and the
# paper's vibrations as a way to the breaking stage (section 1.3). No pendulum: the ground
# and the fastened foundations shake together, across the wall (along y).
# -- 1273 masses: 24 x 53 + the ground mass
#
# Two shakes:
#   1. strong and short: 5.5 mm at 5 Hz for 0.6 s (peak table acceleration 5.4 m/s^2). The wall
#      stands, its most loaded link a third worn (max_damage 0.36 in metrics.csv at t = 1 s).
#   2. smaller and long: 2 mm at 8 Hz from t = 1.5 s (peak acceleration 5.1 m/s^2). Cycle after
#      cycle the joints wear out: the first links break by fatigue after about 1.2 s of it, the
#      loosened bricks rock harder, and the wall comes apart into several fragments (fatigue
#      breaks first, overloads follow once bricks are loose). configs/sweep_quake.yaml maps how
#      fast over the second shake's frequency and amplitude.
#
# Measured (AMD EPYC 2-core VM, f32, dt 1.25e-4 s): no break through t = 2.7 s, the first
# (fatigue) at 2.74 s, more than one fragment from 3.48 s (t_collapse in summary.json), 6
# fragments from 7.2 s; 211 of the 233 breaks by fatigue. Without fatigue (--set
# cement.fatigue=null) the same shaking breaks nothing in 9 s. See README "Fatigue and shaking
# tables".
description: "lego wall on a shaking table: stands through a strong short shake, a long smaller one wears its joints out"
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
  fatigue: {exponent: 3, endurance: 0.2}
environment:
  medium_damping: 1.0e-4
  ground: {stiffness: 2000, damping: 30.0}
  friction: {static: 0.9, kinetic: 0.8}
  foundations: {groups: [wall0.row0], anchor: bottom}
  shaker:
    - {amplitude: [0.0, 0.0055, 0.0], frequency: 5.0, start: 0.3, ramp: 0.1, duration: 0.6}
    - {amplitude: [0.0, 0.002, 0.0], frequency: 8.0, start: 1.5, ramp: 0.5, duration: 7.5}
  collisions: {stiffness: 10000, damping: 0.5}
simulation:
  dt: 1.25e-4
  duration: 9.0
  settle_time: 0.05
  settle_damping: 0.5
  steps_per_launch: 3
output:
  fps: 25
  camera: {direction: [0.5, -1.32, 0.5], fov: 40}
