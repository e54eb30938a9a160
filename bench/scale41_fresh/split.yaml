# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
# two spots at two clusters about as far from the round trip's corner, rayleigh power fading; 41 x 41 points, 25 m cells.
name: scale41_split
grid: {size_m: 1000.0, cell_m: 25.0}
uav:
  start_m: [0.0, 0.0]
  final_m: [0.0, 0.0]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 29
  flight_power_w: 400
  comm_power_w: 40
channel: {cell_edge_snr_db: 10, fading: rayleigh, nlos_factor: 0.05}
users_m:
- [750.0, 200.0]
- [800.0, 300.0]
- [700.0, 300.0]
- [250.0, 750.0]
- [300.0, 800.0]
landing_spots_m:
- [775.0, 275.0]
- [275.0, 775.0]
obstacles:
- x_m: [650.0, 700.0]
  y_m: [350.0, 450.0]
  height_m: 100
