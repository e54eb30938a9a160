# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
# two spots among three towers, -5 dB, rayleigh power fading; 41 x 41 points, 25 m cells.
name: scale41_tower
grid: {size_m: 1000.0, cell_m: 25.0}
uav:
  start_m: [1000.0, 1000.0]
  final_m: [0.0, 0.0]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 30
  flight_power_w: 400
  comm_power_w: 40
channel: {cell_edge_snr_db: -5, fading: rayleigh, nlos_factor: 0.1}
users_m:
- [300.0, 700.0]
- [350.0, 650.0]
- [700.0, 300.0]
- [650.0, 250.0]
- [500.0, 500.0]
landing_spots_m:
- [325.0, 675.0]
- [675.0, 275.0]
obstacles:
- x_m: [400.0, 450.0]
  y_m: [550.0, 650.0]
  height_m: 120
- x_m: [550.0, 600.0]
  y_m: [350.0, 450.0]
  height_m: 120
- x_m: [200.0, 250.0]
  y_m: [200.0, 300.0]
  height_m: 60
