# Paper Fig. 3, -15 dB cell-edge SNR: the optimal UAV ignores the spot and hovers by the cluster.
name: paper_fig3_snr-15
grid: {size_m: 1000, cell_m: 100}
uav:
  start_m: [0, 0]
  final_m: [1000, 1000]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 31
  flight_power_w: 400
  comm_power_w: 40
channel:
  cell_edge_snr_db: -15
  path_loss_exponent: 2
  fading: rayleigh_db
  rayleigh_sigma: 1
  nlos_factor: 0.01
users_m: [[800, 100], [900, 200], [700, 0], [1000, 100], [900, 0], [800, 300], [1000, 300], [700, 200], [300, 900], [500, 600]]
landing_spots_m: [[100, 600]]
obstacles: []
