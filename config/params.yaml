# Parameters of the uav_ls_rl nodes; load with --ros-args --params-file config/params.yaml.
# Each node reads only its own section. "scenario" is a path or a shipped scenario name.
uav_sim_node:
  ros__parameters:
    scenario: paper_fig3_snr10
    step_period_s: 0.0         # 0: step as soon as /uav/cmd arrives; > 0: real-time pace
    battery_voltage_v: 14.8    # nominal pack voltage, only for /uav/battery charge in Ah
    frame_id: map              # frame of the published poses, paths and markers
channel_node:
  ros__parameters:
    scenario: paper_fig3_snr10
    expected: false            # true: expected rates E[R_k] instead of sampled fading
    seed: 0                    # fading generator seed
policy_node:
  ros__parameters:
    scenario: paper_fig3_snr10
    weights: ""                # empty: the shipped weights trained for the scenario
    shield: true               # only actions after which the final point stays reachable
    state_timeout_s: 5.0       # warn and stop commanding after this long without /uav/state
    tally_wait_s: 1.0          # at done, wait this long for the last /sum_rate
    min_subscribers: 1         # first command once /uav/cmd has this many subscribers
    channel_wait_s: 2.0        # before the first command, wait this long for /sum_rate
    frame_id: map              # frame of the published waypoints
    learn: false               # true: adapt from the measured sum_rate after each mission
    save_weights: ""           # with learn: adapted weights written here after each mission
    learn_seed: 0              # with learn: seed of the learner
mission_recorder:
  ros__parameters:
    output: ""                 # MCAP file; empty: mission_<date>_<time>.mcap in the working dir
    stop_at_done: true         # stop at the mission's done state; false: at SIGINT only
    done_wait_s: 2.0           # at done, wait this long for the last sum_rate
mavlink_bridge_node:
  ros__parameters:
    scenario: paper_fig3_snr10
    fcu_url: "udpin:0.0.0.0:14550"  # tcp:127.0.0.1:5760 (ArduPilot SITL), udpin:0.0.0.0:14540 (PX4 SITL), /dev/ttyACM0,57600
    autopilot: auto            # auto (from HEARTBEAT) | ardupilot | px4
    # altitude_m: 40.0         # flying altitude above take-off (m); unset: the scenario's
    origin_north_m: 0.0        # local NED north of grid (0, 0) (m); grid x -> east, y -> north
    origin_east_m: 0.0         # local NED east of grid (0, 0) (m)
    acceptance_radius_m: 2.0   # a waypoint is reached within this 3-D distance (m)
    heartbeat_timeout_s: 3.0   # link lost after this long without the vehicle's HEARTBEAT
    setpoint_rate_hz: 10.0     # position targets re-sent at this rate (>= 2)
    land_on_exit: true         # Ctrl-C lands the vehicle when it is flying
    publish_state: false       # true: publish /uav/state from the vehicle (replaces uav_sim_node)
    # min_step_s: 8.0          # a step ends when reached and this long after its waypoint;
    #                          # unset: the scenario's step time cell_m / speed_mps
    arm_retry_s: 3.0           # wait between arming tries while the autopilot is not ready
    arm_timeout_s: 120.0       # report failure after this long not ready to arm
