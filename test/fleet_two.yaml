# A small fleet of two for the node and SITL tests: both UAVs want the one spot by the
# users; the second spot is farther. About 30 steps a mission.
name: fleet_two
grid: {size_m: 400, cell_m: 100}
uavs:
  - {start_m: [0, 0], final_m: [400, 400], altitude_m: 40, speed_mps: 12.5,
     battery_wh: 6, flight_power_w: 400, comm_power_w: 40}
  - {start_m: [400, 0], final_m: [0, 400], altitude_m: 40, speed_mps: 12.5,
     battery_wh: 5.5, flight_power_w: 400, comm_power_w: 40}
channel:
  cell_edge_snr_db: 10
  path_loss_exponent: 2
  fading: rayleigh_db
  rayleigh_sigma: 1
  nlos_factor: 0.01
users_m: [[200, 0], [200, 100], [300, 100], [100, 100], [0, 300]]
landing_spots_m: [[200, 100], [100, 300]]
obstacles: []
