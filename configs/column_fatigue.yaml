# Reproduces the paper's other way to the breaking stage than an impact (Luciani & Godard 1997,
# section 1.3: the sum of many stresses of low amplitude) on a column that tires: the strong
# column of configs/column_resists.yaml (7 hex_triple blocks hanging from an invisible ceiling,
# cement peaking at 40 N per link), its cement given fatigue
# (tcement.Fatigue), hit again and again by a light pendulum (1 kg instead of 5 kg, released at
# 45 degrees). The bob bounces off the column and swings back into it every half second or so,
# the column swinging on its ceiling too.
#
# No single hit breaks it: the first loads the most stretched links to 0.64 of their peak
# cohesion (without fatigue nothing breaks in the 4 s: cement.fatigue: null). Each hit and the
# ringing after it add damage by Miner's rule. After five hits the most worn link breaks by
# fatigue, at the joint to the ceiling, where the swinging column bends most, and a crack of a
# few links opens there.
#
# Measured (AMD EPYC 2-core VM, f32, dt 1e-4 s): hits at 0.29, 0.86, 1.44, 1.56 and 2.13 s;
# max_damage 0.30 at 0.4 s, 0.83 at 2 s; the first fatigue break at 2.41 s, 3 links broken (all
# by fatigue, between atom 6 and the ceiling) by 3.36 s; still one fragment at 4 s.
description: "column of 7 hex_triple blocks, strong cement that tires, hit again and again by a light pendulum: cracks after some hits"
scene:
  columns:
    - atom: {type: hex_triple, mesh: 0.02, mass: 0.01, stiffness: 20000, damping: 1.0, prestress: 0.01}
      count: 7
      position: [0.0, 0.0, 0.02]   # lowest masses 1 cm above the ground (their contact radius is 1 cm)
      ceiling: true
cement:
  stiffness: 20000          # N/m
  damping: 0.5              # N*s/m
  peak_ratio: 1.10          # peak cohesion 2e4 * 0.10 * 2 cm = 40 N per link
  break_ratio: 1.30
  free_ratio: 1.35
  repulsion_stiffness: 400
  contact_distance: 0.021   # m: masses of different atoms closer than 1.05 mesh are cemented
  fatigue: {exponent: 3, endurance: 0.1}   # N = ((f - 0.1)/0.9)^-3: 2.1 cycles at f = 0.8, 27 at 0.4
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
    bob_mass: 1.0             # a fifth of the destroyer of the other column scenes
    bob_radius: 0.02
    angle: 45
    direction: x
  collisions: {stiffness: 10000, damping: 0.5}
simulation:
  dt: 1.0e-4
  duration: 4.0
  steps_per_launch: 3
  precision: f32
  arch: cpu
  seed: 0
output:
  fps: 25
  resolution: [1280, 720]
  camera: {direction: [-0.64, -0.74, 0.2], fov: 35}   # framed automatically from this side
  style: lines
