# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
# three spots, users scattered, rayleigh power fading, start mid-edge; 41 x 41 points, 25 m cells.
name: scale41_scatter
grid: {size_m: 1000.0, cell_m: 25.0}
uav:
  start_m: [500.0, 0.0]
  final_m: [500.0, 1000.0]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 31
  flight_power_w: 400
  comm_power_w: 40
channel: {cell_edge_snr_db: 0, fading: rayleigh, nlos_factor: 0.1}
users_m:
- [100.0, 400.0]
- [900.0, 600.0]
- [150.0, 500.0]
- [850.0, 500.0]
- [500.0, 900.0]
- [450.0, 100.0]
landing_spots_m:
- [125.0, 425.0]
- [875.0, 575.0]
- [525.0, 875.0]
obstacles:
- x_m: [300.0, 350.0]
  y_m: [400.0, 600.0]
  height_m: 100
- x_m: [650.0, 700.0]
  y_m: [400.0, 600.0]
  height_m: 100
