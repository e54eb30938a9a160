# Parameters of the uav_ls_rl nodes; load with --ros-args --params-file config/params.yaml.
# Each node reads only its own section. "scenario" is a path or a shipped scenario name.
uav_sim_node:
  ros__parameters:
    scenario: paper_fig3_snr10
channel_node:
  ros__parameters:
    scenario: paper_fig3_snr10
policy_node:
  ros__parameters:
    scenario: paper_fig3_snr10
mavlink_bridge_node:
  ros__parameters:
    scenario: paper_fig3_snr10
