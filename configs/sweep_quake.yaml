# Time to collapse of the lego wall on the shaking table (configs/wall_lego_quake.yaml) over the
# second, long shake: its amplitude (across the wall) and its frequency. 4 x 4 = 16 cells, 6 s
# each after the release (the first, strong shake is the same in every cell).
#
# The table's t_collapse column is the first time the wall is in more than one fragment;
# collapse.png maps it ("stands": still whole at 6 s). Measured (README "Fatigue and shaking
# tables"): at 5 and 6.5 Hz the wall stands at every amplitude; at 8 Hz every amplitude brings
# it down (5.32 s at 1 mm to 2.80 s at 3 mm); at 9.5 Hz 2 and 3 mm do (3.32 s, 2.24 s), 1 and
# 1.5 mm not within the 6 s.
#
# Run it:   tcement sweep configs/sweep_quake.yaml --workers 2
name: sweep_quake
base: wall_lego_quake.yaml
set: {simulation.duration: 6.0}
vary:
  environment.shaker.1.frequency: [5.0, 6.5, 8.0, 9.5]
  environment.shaker.1.amplitude.1: [0.001, 0.0015, 0.002, 0.003]
mode: grid
outputs: {video: false, still: true, plots: false, resolution: [320, 240]}
marks:
  wall_lego_quake: {environment.shaker.1.frequency: 8.0, environment.shaker.1.amplitude.1: 0.002}
