# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
# two spots, one behind a tall building, round trip, rayleigh power fading; 41 x 41 points, 25 m cells.
name: scale41_shadow
grid: {size_m: 1000.0, cell_m: 25.0}
uav:
  start_m: [0.0, 1000.0]
  final_m: [0.0, 1000.0]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 30
  flight_power_w: 400
  comm_power_w: 40
channel: {cell_edge_snr_db: 10, fading: rayleigh, nlos_factor: 0.05}
users_m:
- [600.0, 300.0]
- [700.0, 250.0]
- [650.0, 150.0]
- [300.0, 700.0]
- [250.0, 600.0]
landing_spots_m:
- [725.0, 325.0]
- [325.0, 625.0]
obstacles:
- x_m: [500.0, 550.0]
  y_m: [250.0, 400.0]
  height_m: 150
