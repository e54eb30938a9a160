# A dense city: 20-40 users in 3-6 tight clusters, 4-10 buildings that shadow them,
# 1-3 landing spots on free ground, 5-15 dB cell-edge SNR, 1-10% power behind a building.
name: dense_city
seed: 2
grid: {size_m: 1000, cell_m: 100}
uav: {start_m: [0, 0], final_m: [1000, 1000], altitude_m: 40, speed_mps: 12.5,
      battery_wh: 31, flight_power_w: 400, comm_power_w: 40}
channel: {cell_edge_snr_db: [5, 15], path_loss_exponent: 2, fading: rayleigh_db,
          rayleigh_sigma: 1, nlos_factor: [0.01, 0.1]}
users: {count: [20, 40], clusters: [3, 6], spread_m: [30, 80]}
landing_spots: {count: [1, 3]}
buildings: {count: [4, 10], width_m: [40, 120], height_m: [30, 150]}
