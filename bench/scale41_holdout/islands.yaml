# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
# three spots off the users, two user islands, rayleigh power fading, start and final mid-edge; 41 x 41 points, 25 m cells.
name: scale41_islands
grid: {size_m: 1000.0, cell_m: 25.0}
uav:
  start_m: [500.0, 1000.0]
  final_m: [500.0, 0.0]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 31
  flight_power_w: 400
  comm_power_w: 40
channel: {cell_edge_snr_db: 5, fading: rayleigh, nlos_factor: 0.1}
users_m:
- [150.0, 500.0]
- [200.0, 600.0]
- [100.0, 550.0]
- [850.0, 450.0]
- [900.0, 350.0]
landing_spots_m:
- [275.0, 525.0]
- [725.0, 425.0]
- [475.0, 775.0]
obstacles:
- x_m: [600.0, 700.0]
  y_m: [550.0, 600.0]
  height_m: 60
