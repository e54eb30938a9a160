# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
# three spots, a wall of buildings between users, rayleigh power fading, round trip; 81 x 81 points, 12.5 m cells.
name: scale81_ridge
grid: {size_m: 1000.0, cell_m: 12.5}
uav:
  start_m: [0.0, 500.0]
  final_m: [0.0, 500.0]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 31
  flight_power_w: 400
  comm_power_w: 40
channel: {cell_edge_snr_db: 0, fading: rayleigh, nlos_factor: 0.02}
users_m:
- [900.0, 800.0]
- [850.0, 900.0]
- [950.0, 700.0]
- [600.0, 150.0]
- [700.0, 200.0]
landing_spots_m:
- [775.0, 625.0]
- [625.0, 325.0]
- [425.0, 500.0]
obstacles:
- x_m: [500.0, 550.0]
  y_m: [350.0, 650.0]
  height_m: 120
- x_m: [800.0, 840.0]
  y_m: [400.0, 500.0]
  height_m: 90
