# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
# two spots far from a low start and final, users along the top, rayleigh_db fading; 41 x 41 points, 25 m cells.
name: scale41_long
grid: {size_m: 1000.0, cell_m: 25.0}
uav:
  start_m: [0.0, 0.0]
  final_m: [1000.0, 0.0]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 32
  flight_power_w: 400
  comm_power_w: 40
channel: {cell_edge_snr_db: 0, fading: rayleigh_db, nlos_factor: 0.1}
users_m:
- [200.0, 850.0]
- [500.0, 900.0]
- [800.0, 850.0]
- [350.0, 800.0]
- [650.0, 800.0]
landing_spots_m:
- [375.0, 825.0]
- [625.0, 775.0]
obstacles: []
