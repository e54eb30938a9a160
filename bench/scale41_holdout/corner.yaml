# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
# two spots, a dense cluster in one corner and a few users spread, 0 dB, rayleigh power fading; 41 x 41 points, 25 m cells.
name: scale41_corner
grid: {size_m: 1000.0, cell_m: 25.0}
uav:
  start_m: [0.0, 500.0]
  final_m: [1000.0, 500.0]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 29
  flight_power_w: 400
  comm_power_w: 40
channel: {cell_edge_snr_db: 0, fading: rayleigh, nlos_factor: 0.1}
users_m:
- [850.0, 850.0]
- [900.0, 900.0]
- [800.0, 900.0]
- [900.0, 800.0]
- [200.0, 150.0]
- [500.0, 300.0]
landing_spots_m:
- [875.0, 825.0]
- [175.0, 225.0]
obstacles: []
