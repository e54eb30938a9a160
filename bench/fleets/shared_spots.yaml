# Two UAVs on the paper's 11 x 11 grid, one user cluster and two spots beside each other
# in it: both UAVs want the same spot, separation lets one land there.
name: fleet_shared_spots
grid: {size_m: 1000, cell_m: 100}
uavs:
  - {start_m: [0, 0], final_m: [0, 1000], altitude_m: 40, speed_mps: 12.5,
     battery_wh: 20, flight_power_w: 400, comm_power_w: 40}
  - {start_m: [1000, 0], final_m: [1000, 1000], altitude_m: 40, speed_mps: 12.5,
     battery_wh: 20, flight_power_w: 400, comm_power_w: 40}
channel: {cell_edge_snr_db: 10}
users_m: [[500, 500], [600, 500], [500, 600], [400, 500], [500, 400], [600, 600],
          [100, 500], [900, 500]]
landing_spots_m: [[500, 500], [600, 500], [200, 200]]
