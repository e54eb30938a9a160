# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
# two spots off the cluster, 40 m of the users on a coarse grid, rayleigh_db; 41 x 41 points, 25 m cells.
name: scale41_fringe
grid: {size_m: 1000.0, cell_m: 25.0}
uav:
  start_m: [1000.0, 0.0]
  final_m: [0.0, 1000.0]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 31
  flight_power_w: 400
  comm_power_w: 40
channel: {cell_edge_snr_db: -5, fading: rayleigh_db, nlos_factor: 0.1}
users_m:
- [125.0, 125.0]
- [175.0, 100.0]
- [100.0, 175.0]
- [850.0, 875.0]
- [900.0, 825.0]
landing_spots_m:
- [125.0, 125.0]
- [875.0, 850.0]
obstacles:
- x_m: [400.0, 600.0]
  y_m: [450.0, 550.0]
  height_m: 50
