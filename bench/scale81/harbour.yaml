# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
# three spots, users in two clusters and a lone one, rayleigh power fading; 81 x 81 points, 12.5 m cells.
name: scale81_harbour
grid: {size_m: 1000.0, cell_m: 12.5}
uav:
  start_m: [0.0, 0.0]
  final_m: [1000.0, 1000.0]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 31
  flight_power_w: 400
  comm_power_w: 40
channel: {cell_edge_snr_db: 5, fading: rayleigh, nlos_factor: 0.05}
users_m:
- [820.0, 120.0]
- [900.0, 200.0]
- [740.0, 70.0]
- [200.0, 880.0]
- [300.0, 800.0]
- [550.0, 450.0]
landing_spots_m:
- [675.0, 225.0]
- [275.0, 725.0]
- [500.0, 500.0]
obstacles:
- x_m: [600.0, 660.0]
  y_m: [300.0, 360.0]
  height_m: 80
- x_m: [360.0, 420.0]
  y_m: [600.0, 660.0]
  height_m: 60
