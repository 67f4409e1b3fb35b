# The paper's parameter study as a map (Luciani & Godard 1997, figs. 6-8): the column of
# column_breaks_in_three.yaml hit by the same pendulum, over the cement's strength (its peak
# cohesion) and the bob's mass (the impact energy). 6 x 6 = 36 cells.
#
# Strength: cement.peak_ratio at the base's cement stiffness 1e4 N/m on 2 cm links, so the peak
# force per link is 1e4 * (peak_ratio - 1) * 0.02 m: 1.005 -> 1 N, 1.02 -> 4 N (the medium and
# weak columns), 1.20 -> 40 N (the strong column's peak force). The cement stays ductile (cohesion
# down to zero at 30 % stretch, as in the base).
#
# Run it:   tcement sweep configs/sweep_column.yaml --workers 2
# At dt/2:  tcement sweep configs/sweep_column.yaml --workers 2 --set simulation.dt=5e-5 \
#             --out renders/sweeps/sweep_column_dt_half
name: sweep_column
base: column_breaks_in_three.yaml
vary:
  cement.peak_ratio: [1.005, 1.02, 1.05, 1.09, 1.14, 1.20]
  environment.pendulum.bob_mass: [0.5, 1.0, 2.0, 5.0, 10.0, 20.0]
mode: grid
outputs: {video: false, still: true, plots: false, resolution: [320, 240]}
marks:
  # the shipped configs, placed by their peak force per link and bob mass
  column_breaks_in_three: {cement.peak_ratio: 1.02, environment.pendulum.bob_mass: 5.0}
  column_resists (40 N, stiffer): {cement.peak_ratio: 1.20, environment.pendulum.bob_mass: 5.0}
