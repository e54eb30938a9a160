# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
# three spots round a ring of users, round trip from mid-edge, rayleigh power fading; 41 x 41 points, 25 m cells.
name: scale41_orbit
grid: {size_m: 1000.0, cell_m: 25.0}
uav:
  start_m: [500.0, 0.0]
  final_m: [500.0, 0.0]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 30
  flight_power_w: 400
  comm_power_w: 40
channel: {cell_edge_snr_db: 5, fading: rayleigh, nlos_factor: 0.1}
users_m:
- [500.0, 750.0]
- [300.0, 550.0]
- [700.0, 550.0]
- [450.0, 650.0]
- [600.0, 700.0]
landing_spots_m:
- [325.0, 575.0]
- [675.0, 525.0]
- [525.0, 775.0]
obstacles: []
