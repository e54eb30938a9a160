# Two UAVs on the paper's 11 x 11 grid with its users, spots and building (Fig. 4).
name: fleet_building
grid: {size_m: 1000, cell_m: 100}
uavs:
  - {start_m: [0, 0], final_m: [1000, 1000], altitude_m: 40, speed_mps: 12.5,
     battery_wh: 20, flight_power_w: 400, comm_power_w: 40}
  - {start_m: [0, 1000], final_m: [1000, 0], altitude_m: 40, speed_mps: 12.5,
     battery_wh: 20, flight_power_w: 400, comm_power_w: 40}
channel: {cell_edge_snr_db: 10, nlos_factor: 0.01}
users_m: [[800, 100], [900, 200], [700, 0], [1000, 100], [900, 0], [800, 300], [1000, 300],
          [700, 200], [300, 900], [500, 600]]
landing_spots_m: [[600, 600], [100, 700]]
obstacles:
  - {x_m: [612, 693], y_m: [487, 583], height_m: 200}
