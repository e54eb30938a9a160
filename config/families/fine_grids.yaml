# The paper's area, UAV and channel on finer grids: 21 or 41 points per axis (50 m or
# 25 m cells), 5-15 users in 1-3 clusters, 1-2 landing spots, up to 2 buildings.
name: fine_grids
seed: 4
grid: {size_m: 1000, points: [21, 41]}
uav: {start_m: [0, 0], final_m: [1000, 1000], altitude_m: 40, speed_mps: 12.5,
      battery_wh: 31, flight_power_w: 400, comm_power_w: 40}
channel: {cell_edge_snr_db: 10, path_loss_exponent: 2, fading: rayleigh_db,
          rayleigh_sigma: 1, nlos_factor: [0.01, 0.1]}
users: {count: [5, 15], clusters: [1, 3], spread_m: [50, 150]}
landing_spots: {count: [1, 2]}
buildings: {count: [0, 2], width_m: [40, 100], height_m: [30, 150]}
