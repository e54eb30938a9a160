# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The training configuration loads no torch: presets, checks and YAML without network code.

Checked in a fresh interpreter, as ``test_core_no_ros`` checks the core for ROS: the
configuration module is imported, a configuration built from a preset and a layer, checked
against a scenario and printed as YAML, and then ``torch`` must not be among the modules.
"""

from __future__ import annotations

import json
import subprocess
import sys

from nodes_support import REPO


def _loaded_after(code: str) -> list[str]:
    code += "\nimport sys, json\nprint(json.dumps(sorted(sys.modules)))\n"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=REPO)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.splitlines()[-1])


def test_the_configuration_module_loads_no_torch():
    loaded = _loaded_after(
        "from uav_ls_rl import train_config as tc\n"
        "from uav_ls_rl.mission import MissionModel\n"
        "from uav_ls_rl.scenario import load_scenario\n"
        "model = MissionModel(load_scenario('paper_fig3_snr10'))\n"
        "cfg = tc.build_config(tc.auto_preset(model), [('--set', {'n_step': 8})])\n"
        "tc.check_training(cfg, model)\n"
        "assert tc.config_yaml(cfg).count('n_step: 8') == 1\n")
    assert "uav_ls_rl.train_config" in loaded
    assert [m for m in loaded if m.split(".")[0] == "torch"] == []


def test_the_check_sees_torch_when_it_is_loaded():
    """The trainer does load torch: the test above would see an import of it."""
    loaded = _loaded_after("import uav_ls_rl.dqn\n")
    assert "torch" in loaded and "uav_ls_rl.train_config" in loaded
