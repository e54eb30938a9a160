# Parameters of the uav_ls_rl nodes; load with --ros-args --params-file config/params.yaml.
# Each node reads only its own section, in any namespace (the /** keys: a mission launched
# with namespace:=uav1 reads the same file). "scenario" is a path or a shipped scenario name.
/**/uav_sim_node:
  ros__parameters:
    scenario: paper_fig3_snr10
    step_period_s: 0.0         # 0: step as soon as /uav/cmd arrives; > 0: real-time pace
    battery_voltage_v: 14.8    # nominal pack voltage, only for /uav/battery charge in Ah
    frame_id: map              # frame of the published poses, paths and markers
/**/channel_node:
  ros__parameters:
    scenario: paper_fig3_snr10
    expected: false            # true: expected rates E[R_k] instead of sampled fading
    seed: 0                    # fading generator seed
/**/policy_node:
  ros__parameters:
    scenario: paper_fig3_snr10
    weights: ""                # empty: the shipped weights trained for the scenario
    shield: true               # only actions after which the final point stays reachable
    state_timeout_s: 5.0       # warn and stop commanding after this long without /uav/state
    tally_wait_s: 1.0          # at done, wait this long for the last step_sum_rate answer
    min_subscribers: 1         # first command once /uav/cmd has this many subscribers
    channel_wait_s: 2.0        # before the first command, wait this long for the channel
    frame_id: map              # frame of the published waypoints
    learn: false               # true: adapt from the measured rates after each mission
    save_weights: ""           # with learn: adapted weights written here after each mission
    learn_seed: 0              # with learn: seed of the learner
/**/mission_recorder:
  ros__parameters:
    output: ""                 # MCAP file; empty: mission_<date>_<time>.mcap in the working dir
    stop_at_done: true         # stop at the mission's done state; false: at SIGINT only
    done_wait_s: 2.0           # at done, wait this long for the channel's last answer
# The fleet (launch/fleet.launch.py): the reservation and channel nodes serve it from the
# root namespace; each UAV's simulator and fleet_policy_node run in /uav<k>.
/**/reservation_node:
  ros__parameters:
    scenario: paper_fig3_snr10   # a fleet scenario; one with uav: is a fleet of one
    uavs: 0                    # the fleet's size, checked against the scenario (0: its own)
/**/fleet_channel_node:
  ros__parameters:
    scenario: paper_fig3_snr10
    uavs: 0                    # the fleet's size, checked against the scenario (0: its own)
    expected: false            # true: expected rates E[R_k] instead of sampled fading
    seed: 0                    # fading generator seed
/**/fleet_policy_node:
  ros__parameters:
    scenario: paper_fig3_snr10
    planner: priority          # the joint plan followed: priority or joint
    weights: ""                # fleet weights: fly the learned policy instead of a plan
    min_subscribers: 1         # first command once uav/cmd has this many subscribers
    tally_wait_s: 1.0          # at done, wait this long for the last step_sum_rate answer
    frame_id: map              # frame of the published waypoints
/**/mavlink_bridge_node:
  ros__parameters:   # every parameter is described in docs/mavlink.md
    scenario: "paper_fig3_snr10"
    fcu_url: "udpin:0.0.0.0:14550"
    autopilot: "auto"
    # altitude_m: 40.0   # unset: the scenario's altitude_m
    origin_north_m: 0.0
    origin_east_m: 0.0
    acceptance_radius_m: 2.0
    heartbeat_rate_hz: 1.0
    heartbeat_timeout_s: 3.0
    setpoint_rate_hz: 10.0
    land_on_exit: true
    land_when_done: true
    publish_state: false
    # min_step_s: 10.0   # unset: the scenario's step_s
    battery_source: "min"
    drain_tolerance: 0.1
    frame_id: "map"
    arm_retry_s: 3.0
    arm_timeout_s: 120.0
    preflight: "enforce"   # config/ardupilot_mission.parm satisfies the contract
    fence_margin_m: 50.0
    policy_timeout_s: 30.0
