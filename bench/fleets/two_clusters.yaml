# Two UAVs on the paper's 11 x 11 grid, two user clusters, a landing spot by each.
name: fleet_two_clusters
grid: {size_m: 1000, cell_m: 100}
uavs:
  - {start_m: [0, 0], final_m: [1000, 1000], altitude_m: 40, speed_mps: 12.5,
     battery_wh: 20, flight_power_w: 400, comm_power_w: 40}
  - {start_m: [1000, 0], final_m: [0, 1000], altitude_m: 40, speed_mps: 12.5,
     battery_wh: 20, flight_power_w: 400, comm_power_w: 40}
channel: {cell_edge_snr_db: 10}
users_m: [[800, 100], [900, 200], [700, 0], [1000, 100], [800, 300],
          [100, 800], [200, 900], [0, 700], [300, 800], [200, 700]]
landing_spots_m: [[800, 200], [200, 800]]
