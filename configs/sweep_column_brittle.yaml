# The map of sweep_column.yaml with the weak column's brittle cement (column_shatters.yaml:
# cohesion ends at 6 % stretch instead of 30 %): the same strength axis (peak force per link
# 1e4 N/m * (peak_ratio - 1) * 0.02 m, kept under the break ratio 1.06) and bob masses.
# 6 x 6 = 36 cells.
#
# Run it:   tcement sweep configs/sweep_column_brittle.yaml --workers 2
name: sweep_column_brittle
base: column_shatters.yaml
vary:
  cement.peak_ratio: [1.005, 1.01, 1.02, 1.03, 1.04, 1.05]
  environment.pendulum.bob_mass: [0.5, 1.0, 2.0, 5.0, 10.0, 20.0]
mode: grid
outputs: {video: false, still: true, plots: false, resolution: [320, 240]}
marks:
  column_shatters: {cement.peak_ratio: 1.02, environment.pendulum.bob_mass: 5.0}
