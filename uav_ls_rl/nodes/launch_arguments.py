# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The launch files' arguments: node parameters on top of a params file, only where set.

``launch/mission.launch.py`` and ``launch/flight.launch.py`` give every node the
``params_file`` (default the installed ``config/params.yaml``) and then only the
arguments the user set on the launch line: an argument left unset leaves the file's
value, so that an edit of ``params.yaml`` (or a user's own params file) takes effect.
An argument that does not exist or a value of the wrong type stops the launch with one
line from ``launch`` ("Caught exception in launch ...: mission.launch.py: ..."), not a
traceback and not a mission that silently ignores it.

Imports ``launch`` and ``launch_ros`` only: ``ros2 launch`` may run under a Python that
does not see the venv's torch or pymavlink.
"""

from __future__ import annotations

import os
import sys

from launch.actions import DeclareLaunchArgument
from launch.substitutions import PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = "uav_ls_rl"
#: The value of an argument the user did not set: the params file's value stands.
UNSET = ""
#: Arguments that are not node parameters, with their defaults and descriptions.
COMMON = {
    "params_file": (PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "params.yaml"]),
                    "node parameters (each node reads its own section); the arguments set "
                    "on the launch line override it"),
    "namespace": ("", "namespace of the nodes and their topics (uav1: /uav1/uav/state, ...)"),
}


#: Settings of launch itself that any launch file takes (seconds from SIGINT to SIGTERM, ...).
LAUNCH_SETTINGS = ("sigterm_timeout", "sigkill_timeout")


def _bool(text: str) -> bool:
    if text.lower() not in ("true", "false"):
        raise ValueError(text)
    return text.lower() == "true"


#: Launch argument types by the name the launch files use, and how each is read.
TYPES = {"str": str, "float": float, "int": int, "bool": _bool}
_TYPE_WORDS = {"str": "a string", "float": "a number", "int": "an integer",
               "bool": "true or false"}


def declare(arguments: dict[str, tuple[str, str]], common: tuple[str, ...]) -> list:
    """``DeclareLaunchArgument`` of ``common`` and of each ``name: (type, description)``."""
    declared = [DeclareLaunchArgument(name, default_value=COMMON[name][0],
                                      description=COMMON[name][1]) for name in common]
    declared += [DeclareLaunchArgument(name, default_value=UNSET,
                                       description=f"{text} [unset: the params file's]")
                 for name, (_, text) in arguments.items()]
    return declared


def given_values(context, arguments: dict[str, tuple[str, str]], launch_file: str,
                 common: tuple[str, ...]) -> dict[str, object]:
    """The arguments the user set, typed; ``RuntimeError`` (launch's one line) otherwise.

    An unknown ``name:=value`` is caught on the command line of the launch process when
    it names this file (``ros2 launch PKG FILE ...``); a file included from another
    launch file leaves that file's arguments to it.
    """
    name_of_file = os.path.basename(launch_file)
    if any(os.path.basename(word) == name_of_file for word in sys.argv):
        known = set(arguments) | set(common)
        for word in context.argv:
            name = word.split(":=", 1)[0]
            if ":=" in word and name not in known | set(LAUNCH_SETTINGS):
                raise RuntimeError(f"{name_of_file}: no launch argument '{name}' (it takes "
                                   f"{', '.join(sorted(known))}; set other node parameters "
                                   "in a params_file)")
    values = {}
    for name, (kind, _) in arguments.items():
        text = context.launch_configurations.get(name, UNSET)
        if text == UNSET:
            continue
        try:
            values[name] = TYPES[kind](text)
        except ValueError:
            raise RuntimeError(f"{name_of_file}: {name}:={text} is not {_TYPE_WORDS[kind]}") \
                from None
        if kind == "str":   # kept a string: launch_ros would read '10' as an integer
            values[name] = ParameterValue(text, value_type=str)
    return values


def nodes(context, arguments, executables, launch_file: str, common: tuple[str, ...],
          fixed=None) -> list:
    """One ``Node`` per executable: the params file, then the arguments set, then ``fixed``.

    ``executables`` maps each executable to the argument names it takes as parameters;
    the nodes are in the ``namespace`` argument where ``common`` has one.
    """
    values = given_values(context, arguments, launch_file, common)
    params_file = context.launch_configurations["params_file"]
    namespace = context.launch_configurations["namespace"] if "namespace" in common else None
    started = []
    for executable, names in executables.items():
        params = {name: values[name] for name in names if name in values}
        params.update((fixed or {}).get(executable, {}))
        started.append(Node(package=PACKAGE, executable=executable, name=executable,
                            namespace=namespace, output="screen", emulate_tty=True,
                            parameters=[params_file, params]))
    return started
