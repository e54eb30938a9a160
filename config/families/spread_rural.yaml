# Spread rural land: a 1.5 km square (16 x 16 points), 4-12 users spread wide in 2-6 loose
# groups, no buildings, Rayleigh fading, -5 to 5 dB cell-edge SNR, 1-2 landing spots.
name: spread_rural
seed: 3
grid: {size_m: 1500, cell_m: 100}
uav: {start_m: [0, 0], final_m: [1500, 1500], altitude_m: 40, speed_mps: 12.5,
      battery_wh: 45, flight_power_w: 400, comm_power_w: 40}
channel: {cell_edge_snr_db: [-5, 5], path_loss_exponent: 2, fading: [rayleigh, rayleigh_db],
          rayleigh_sigma: 1, nlos_factor: 0.01}
users: {count: [4, 12], clusters: [2, 6], spread_m: [150, 400]}
landing_spots: {count: [1, 2]}
buildings: {count: 0}
