# The large-grid study: 2 km x 2 km at 20 m (101 x 101 = 10,201 points), 1,000 UEs, 16/20/24 MBSs,
# T from the minimum feasible duration to 600 s every 40 s (delta = 1.6 s), all four methods.
# About 0.3-0.5 s of reward table per layout plus ~0.2 s per plan: meant for --scheduler on a cluster.
#   uav-cell-reproduce --out out/large --sweep config/sweeps/large_grid.yaml --scheduler tcp://HOST:8786
mbs: [16, 20, 24]
ues: 1000
grid_step: 20
networks: 200
t_max: 600
t_step: 40
design: paired
mission:
  area: [0, 0, 2000, 2000]
  goal: [2000, 2000]
  delta: 1.6
