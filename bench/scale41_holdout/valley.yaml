# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
# two spots, a row of buildings between two user groups, rayleigh_db fading; 41 x 41 points, 25 m cells.
name: scale41_valley
grid: {size_m: 1000.0, cell_m: 25.0}
uav:
  start_m: [1000.0, 0.0]
  final_m: [0.0, 1000.0]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 32
  flight_power_w: 400
  comm_power_w: 40
channel: {cell_edge_snr_db: 10, fading: rayleigh_db, nlos_factor: 0.05}
users_m:
- [200.0, 200.0]
- [300.0, 150.0]
- [150.0, 350.0]
- [700.0, 800.0]
- [800.0, 750.0]
- [850.0, 900.0]
landing_spots_m:
- [225.0, 275.0]
- [775.0, 825.0]
obstacles:
- x_m: [450.0, 500.0]
  y_m: [100.0, 900.0]
  height_m: 90
