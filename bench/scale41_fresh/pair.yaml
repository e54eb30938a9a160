# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
# two spots side by side at one cluster, a third at a far one, rayleigh power fading; 41 x 41 points, 25 m cells.
name: scale41_pair
grid: {size_m: 1000.0, cell_m: 25.0}
uav:
  start_m: [0.0, 0.0]
  final_m: [1000.0, 0.0]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 31
  flight_power_w: 400
  comm_power_w: 40
channel: {cell_edge_snr_db: 10, fading: rayleigh, nlos_factor: 0.05}
users_m:
- [400.0, 400.0]
- [450.0, 350.0]
- [350.0, 450.0]
- [800.0, 850.0]
- [850.0, 800.0]
- [750.0, 900.0]
landing_spots_m:
- [375.0, 375.0]
- [475.0, 425.0]
- [825.0, 825.0]
obstacles:
- x_m: [600.0, 650.0]
  y_m: [600.0, 700.0]
  height_m: 70
