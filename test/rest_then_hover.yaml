# A plan that rests at the landing spot and then hovers over the users, leaving with the
# battery used to the last unit: staying beats leaving at every battery level but one in
# eleven. The kept network's fit needs the battery's phase in its input to fly it.
name: rest_then_hover
grid:
  size_m: 1000
  cell_m: 100
uav:
  start_m: [0, 0]
  final_m: [1000, 1000]
  altitude_m: 40
  speed_mps: 12.5
  battery_wh: 31
  flight_power_w: 400
  comm_power_w: 40
channel:
  cell_edge_snr_db: -20
users_m:
  - [1000, 400]
  - [1000, 150]
  - [1000, 450]
  - [850, 250]
  - [900, 300]
  - [1000, 350]
  - [1000, 450]
  - [650, 700]
  - [650, 800]
  - [450, 1000]
  - [300, 1000]
  - [600, 1000]
landing_spots_m:
  - [600, 0]
obstacles: []
