# Paper Fig. 4, obstacle with NLOS factor 0.1: the diagonal spot (600,600) wins.
name: paper_fig4_beta0.1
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
  cell_edge_snr_db: 10
  path_loss_exponent: 2
  fading: rayleigh_db
  rayleigh_sigma: 1
  nlos_factor: 0.1
users_m: [[800, 100], [900, 200], [700, 0], [1000, 100], [900, 0], [800, 300], [1000, 300], [700, 200], [300, 900], [500, 600]]
landing_spots_m: [[600, 600], [100, 700]]
obstacles:
  - {x_m: [612, 693], y_m: [487, 583], height_m: 200}
