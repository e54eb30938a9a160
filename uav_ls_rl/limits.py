# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The resource limits of one scenario and of user files: the one home of every limit.

A scenario that validates can still imply more work than a machine can do: a 100 kWh
battery counted in 40 J units, a million users, a fading quadrature of billions of nodes.
:func:`check_scenario_work` computes what a scenario implies from its numbers alone (no
table is built) and refuses what exceeds a limit below with one line naming the key and the
limit. Every limit admits the paper's scenarios at ``cell_m`` down to 12.5 m (81 x 81
points, 2,790 battery levels). ``docs/limits.md`` lists them.
"""

from __future__ import annotations

from uav_ls_rl.errors import UserError

#: Largest scenario or parameter file read (bytes); checked before parsing.
MAX_FILE_BYTES = 4 * 1024 * 1024
#: Largest weights or checkpoint file read (bytes); checked before unpickling.
MAX_WEIGHTS_BYTES = 64 * 1024 * 1024
MAX_CHECKPOINT_BYTES = 1024 * 1024 * 1024
#: Q-network shape a weights file may ask for (``network_shape.check_network_shape``); its
#: parameters must also fit a weights file (MAX_WEIGHTS_BYTES, less WEIGHTS_METADATA_BYTES).
MAX_HIDDEN_LAYERS = 8
MAX_HIDDEN_WIDTH = 4096
WEIGHTS_METADATA_BYTES = 1024 * 1024
#: Deepest nesting of lists and mappings in a YAML file.
MAX_YAML_DEPTH = 32
#: Most YAML nodes a file may describe, every alias counted as the whole node it repeats.
MAX_YAML_NODES = 200_000
#: Longest text of a value quoted in an error message.
MAX_QUOTED_CHARS = 60

#: Grid points per axis (``size_m / cell_m + 1``).
MAX_GRID_POINTS_PER_AXIS = 401
#: Users (``users_m``), landing spots and obstacles.
MAX_USERS = 1_000
MAX_OBSTACLES = 1_000
#: UAVs in one fleet scenario (``uavs:``).
MAX_FLEET_UAVS = 16
#: States of the exact joint optimum of a fleet: battery levels and grid points of every UAV
#: (9 bytes each); the joint planner is exact, and its table grows as the product.
MAX_FLEET_PLAN_STATES = 50_000_000
#: Distinct battery levels a mission can reach (the optimum's table has one row each).
MAX_BATTERY_LEVELS = 200_000
#: States of the optimum's table: battery levels x grid points (9 bytes each).
MAX_PLAN_STATES = 50_000_000
#: Steps of the longest possible mission (every step a landed rest).
MAX_MISSION_STEPS = 100_000
#: Entries of the per-user rate tables: grid points x users.
MAX_RATE_ENTRIES = 2_000_000
#: Nodes of the ``rayleigh_db`` fading quadrature.
MAX_QUADRATURE_NODES = 20_000
#: Expected-rate work: grid points x users x quadrature nodes (about 10 s at the limit).
MAX_QUADRATURE_WORK = 1_000_000_000
#: Shadowing test work: grid points x users x obstacles (its temporaries hold 3 floats each).
MAX_SHADOW_WORK = 5_000_000
#: Entries of the trainer's one-hot observation table: grid points x (grid points + 2).
MAX_ONEHOT_ENTRIES = 100_000_000
#: Missions flown at once by ``evaluate --episodes`` and their observation entries.
MAX_EPISODES = 100_000
MAX_BATCH_OBS_ENTRIES = 50_000_000
#: Learning missions of one ``adapt`` run, and the measured steps it may keep (missions x
#: the longest mission; 48 bytes each in memory and in its checkpoint).
MAX_ADAPT_MISSIONS = 10_000
MAX_ADAPT_STEPS = 2_000_000
#: Seeds: what numpy and torch both accept.
MAX_SEED = 2 ** 63 - 1


def _refuse(key: str, what: str, value: float, limit: float) -> UserError:
    return UserError(f"{key}: implies {what} {value:,.0f}, above the limit {limit:,.0f} "
                     f"(see docs/limits.md)")


def check_scenario_work(scenario) -> None:
    """Refuse a validated scenario whose tables or missions exceed a limit of this module."""
    from uav_ls_rl.channel import rayleigh_db_node_count
    from uav_ls_rl.mission import Energy

    points = scenario.grid_points ** 2
    users = len(scenario.users_m)
    if users > MAX_USERS:
        raise _refuse("users_m", "users", users, MAX_USERS)
    if len(scenario.obstacles) > MAX_OBSTACLES:
        raise _refuse("obstacles", "obstacles", len(scenario.obstacles), MAX_OBSTACLES)
    if points * users > MAX_RATE_ENTRIES:
        raise _refuse("users_m", "grid points x users", points * users, MAX_RATE_ENTRIES)
    shadow = points * users * len(scenario.obstacles)
    if shadow > MAX_SHADOW_WORK:
        raise _refuse("obstacles", "grid points x users x obstacles", shadow, MAX_SHADOW_WORK)
    if scenario.fading == "rayleigh_db":
        nodes = rayleigh_db_node_count(scenario.rayleigh_sigma)
        if nodes > MAX_QUADRATURE_NODES:
            raise _refuse("channel.rayleigh_sigma", "quadrature nodes", nodes,
                          MAX_QUADRATURE_NODES)
        if points * users * nodes > MAX_QUADRATURE_WORK:
            raise _refuse("channel.rayleigh_sigma", "grid points x users x quadrature nodes",
                          points * users * nodes, MAX_QUADRATURE_WORK)
    try:
        energy = Energy.from_scenario(scenario)
    except ValueError:
        raise UserError("uav.battery_wh: the battery and the step energies share no unit "
                        "coarse enough to count in (see docs/limits.md)") from None
    top = max(energy.last_spent + energy.flight_units, 0)
    steps = longest_mission_steps(energy)
    if steps > MAX_MISSION_STEPS:
        raise _refuse("uav.battery_wh", "mission steps", steps, MAX_MISSION_STEPS)
    levels = min(top + 1, (top // energy.flight_units + 1) * steps)
    if levels > MAX_BATTERY_LEVELS:
        raise _refuse("uav.battery_wh", "battery levels", levels, MAX_BATTERY_LEVELS)
    if levels * points > MAX_PLAN_STATES:
        raise _refuse("uav.battery_wh", "battery levels x grid points", levels * points,
                      MAX_PLAN_STATES)


def check_onehot(model) -> None:
    """Refuse training a one-hot network on a grid whose observation table is too large."""
    entries = model.num_points * (model.num_points + 2)
    if entries > MAX_ONEHOT_ENTRIES:
        raise _refuse("grid.cell_m", "one-hot observation entries", entries,
                      MAX_ONEHOT_ENTRIES)


def check_episodes(episodes: int, obs_size: int, option: str = "--episodes") -> None:
    """Refuse flying more missions at once than :data:`MAX_EPISODES` (or their observations)."""
    if not 1 <= episodes <= MAX_EPISODES:
        raise UserError(f"{option} must be in 1..{MAX_EPISODES:,}, got {episodes}")
    if episodes * obs_size > MAX_BATCH_OBS_ENTRIES:
        raise _refuse(option, "observation entries", episodes * obs_size,
                      MAX_BATCH_OBS_ENTRIES)


def check_seed(seed: int, option: str = "--seed") -> None:
    """Refuse a seed outside ``0..MAX_SEED``."""
    if not 0 <= seed <= MAX_SEED:
        raise UserError(f"{option} must be in 0..2**63-1, got {quoted(seed)}")


def longest_mission_steps(energy) -> int:
    """Steps of the longest possible mission (every step a landed rest) of an ``Energy``."""
    return max(energy.last_spent + energy.flight_units, 0) // energy.landed_units + 1


def check_adapt_missions(missions: int, model, option: str = "--missions") -> None:
    """Refuse more learning missions than :data:`MAX_ADAPT_MISSIONS` or their measurements."""
    if not 1 <= missions <= MAX_ADAPT_MISSIONS:
        raise UserError(f"{option} must be in 1..{MAX_ADAPT_MISSIONS:,}, got {quoted(missions)}")
    steps = missions * longest_mission_steps(model.energy)
    if steps > MAX_ADAPT_STEPS:
        raise _refuse(option, "measured steps (missions x the longest mission)", steps,
                      MAX_ADAPT_STEPS)


def quoted(value) -> str:
    """``repr(value)`` cut to :data:`MAX_QUOTED_CHARS`, safe for unbounded values.

    Containers are named by type only: their repr would walk (and expand) them.
    """
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        return f"<an integer of about {int(value.bit_length() * 0.30103)} digits>"
    if isinstance(value, str):
        text = repr(value[:MAX_QUOTED_CHARS])
    elif isinstance(value, (int, float, bool)) or value is None:
        text = repr(value)
    else:
        text = f"<{type(value).__name__}>"
    return text if len(text) <= MAX_QUOTED_CHARS else text[:MAX_QUOTED_CHARS - 3] + "..."


#: Physical range ``[low, high]`` of every number of a scenario file, by key (``docs/limits.md``).
#: A key whose low end is 0 excluded says so with ``positive``; coordinates of users, spots,
#: start and final lie in the area ``[0, size_m]`` as well.
PHYSICAL_RANGES: dict[str, tuple[float, float, bool]] = {
    # key: (low, high, positive)
    "grid.size_m": (1.0, 100_000.0, True),
    "grid.cell_m": (0.0, 100_000.0, True),
    "uav.altitude_m": (0.1, 10_000.0, True),
    "uav.speed_mps": (0.01, 1_000.0, True),
    "uav.battery_wh": (0.0, 1_000_000.0, True),
    "uav.flight_power_w": (0.0, 1_000_000.0, True),
    "uav.comm_power_w": (0.0, 1_000_000.0, True),
    "channel.cell_edge_snr_db": (-100.0, 100.0, False),
    "channel.path_loss_exponent": (0.5, 10.0, True),
    "channel.rayleigh_sigma": (0.0, 100.0, True),
    "channel.nlos_factor": (0.0, 1.0, False),
    "obstacle.height_m": (0.0, 100_000.0, True),
    "coordinate": (-10_000_000.0, 10_000_000.0, False),
}
#: Longest scenario ``name`` (characters).
MAX_NAME_CHARS = 200

#: Range ``[low, high]`` of every integer hyperparameter of ``dqn.DqnConfig``.
TRAINING_INT_RANGES: dict[str, tuple[int, int]] = {
    "num_envs": (1, 4_096),
    "n_step": (1, 1_000),
    "batch_size": (1, 65_536),
    "buffer_size": (1, 10_000_000),
    "learning_starts": (1, 10_000_000),
    "gradient_steps": (1, 1_000),
    "target_update_steps": (1, 10_000_000),
    "eval_every_episodes": (1, 10_000_000),
    "torch_threads": (1, 256),
    "stall_episodes": (0, 10_000_000),
    "coarse_fine_attempts": (0, 6),
}
#: Largest reward of one step, in the trainer's units: n-step returns and Q-values of the
#: longest mission stay far inside float32 (3.4e38).
MAX_STEP_REWARD = 1e30
#: Most missions of one ``demo --learn``.
MAX_DEMO_MISSIONS = 1_000
#: Memory a training run may need by its own estimate (``check_training_memory``).
MAX_TRAINING_BYTES = 4 * 1024 ** 3
#: Of a checkpoint's 1 GiB, what the per-mission tables (metrics, greedy checks) may use.
CHECKPOINT_TABLES_BYTES = 256 * 1024 ** 2
#: Bytes of one stored transition (``replay.ReplayBuffer``: five int64 and two float32).
REPLAY_TRANSITION_BYTES = 5 * 8 + 2 * 4


def _size(count: float) -> str:
    """Bytes for people: ``1.5 GiB``."""
    for unit, scale in (("GiB", 1024 ** 3), ("MiB", 1024 ** 2), ("KiB", 1024)):
        if count >= scale:
            return f"{count / scale:.1f} {unit}"
    return f"{count:.0f} B"


def training_memory(cfg, obs_size: int, parameters: int, users: int) -> dict[str, int]:
    """The memory a training run needs, in bytes, by the key that drives each part.

    An estimate from the configuration alone, made before anything is allocated:
    ``buffer_size`` the replay buffer; ``batch_size`` one gradient step's minibatch (the
    observations of both ends, the activations of the three forward passes and their
    gradients); ``num_envs`` the acting pass, the missions' state and their sampled rates;
    ``n_step`` the n-step ring of every mission; ``hidden`` the network's parameters in
    every copy a run keeps (network, target, gradient, two Adam moments, best weights and
    those of a checkpoint being written). With the curriculum a coarse stage's attempt and
    its best one hold a buffer each beside the run's.
    """
    width = sum(cfg.hidden) + 16
    buffers = 3 if cfg.curriculum else 1
    return {
        "buffer_size": buffers * cfg.buffer_size * REPLAY_TRANSITION_BYTES,
        "batch_size": cfg.batch_size * 4 * (4 * obs_size + 6 * width + 64),
        "num_envs": cfg.num_envs * (4 * (2 * obs_size + 2 * width) + 8 * (users + 64)),
        "n_step": cfg.num_envs * cfg.n_step * 32,
        "hidden": parameters * 4 * 8,
    }


def check_training_memory(cfg, obs_size: int, parameters: int, users: int) -> None:
    """Refuse a run whose memory estimate or checkpoint exceeds its limit, naming the key.

    The checkpoint holds the replay buffer and five copies of the parameters (network,
    target, two Adam moments, best weights); it must stay loadable by ``--resume``
    (MAX_CHECKPOINT_BYTES, with CHECKPOINT_TABLES_BYTES kept for the per-mission tables).
    """
    parts = training_memory(cfg, obs_size, parameters, users)
    total = sum(parts.values())
    if total > MAX_TRAINING_BYTES:
        key = max(parts, key=parts.get)
        shown = ", ".join(f"{name} {_size(parts[name])}" for name in parts)
        raise UserError(f"{key}: implies about {_size(total)} of training memory, above the "
                        f"limit {_size(MAX_TRAINING_BYTES)} ({shown}; see docs/limits.md)")
    checkpoint = {"buffer_size": cfg.buffer_size * REPLAY_TRANSITION_BYTES,
                  "hidden": parameters * 4 * 5}
    room = MAX_CHECKPOINT_BYTES - CHECKPOINT_TABLES_BYTES
    if sum(checkpoint.values()) > room:
        key = max(checkpoint, key=checkpoint.get)
        raise UserError(f"{key}: implies a checkpoint of about "
                        f"{_size(sum(checkpoint.values()))} (replay buffer and five copies "
                        f"of the network), above the limit {_size(room)} that --resume "
                        f"reads (see docs/limits.md)")
