# The paper's grid, UAV and channel (11 x 11 points of 100 m, 10 dB cell-edge SNR, one
# landing spot) with random users: 5-15 of them in 1-3 clusters, and a random spot.
name: paper_random
seed: 1
grid: {size_m: 1000, cell_m: 100}
uav: {start_m: [0, 0], final_m: [1000, 1000], altitude_m: 40, speed_mps: 12.5,
      battery_wh: 31, flight_power_w: 400, comm_power_w: 40}
channel: {cell_edge_snr_db: 10, path_loss_exponent: 2, fading: rayleigh_db,
          rayleigh_sigma: 1, nlos_factor: 0.01}
users: {count: [5, 15], clusters: [1, 3], spread_m: [50, 150]}
landing_spots: {count: 1}
buildings: {count: 0}
