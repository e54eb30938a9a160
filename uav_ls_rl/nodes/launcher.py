# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``ros2 launch`` without ros2cli: ``python -m uav_ls_rl.nodes.launcher [PKG] FILE [a:=v ...]``.

What ``ros2 launch`` does, with the ``launch`` and ``launch_ros`` packages alone: the
file (a path, or a name in ``PKG``'s share folder, found through ``AMENT_PREFIX_PATH``)
is included in a ``launch.LaunchService`` with the ``name:=value`` arguments, and the
service runs until the processes end or Ctrl-C (SIGINT) stops them. ``--show-args``
lists the file's arguments. The exit code is the service's (1 when launch caught an
error, which it reports in one line); a malformed command line exits 2.
"""

from __future__ import annotations

import sys
from pathlib import Path

USAGE = ("usage: python -m uav_ls_rl.nodes.launcher [--show-args] [PACKAGE] FILE "
         "[name:=value ...]")


def _fail(text: str) -> int:
    print(f"launcher: {text}", file=sys.stderr)
    return 2


def _launch_file(words: list[str]) -> Path:
    """The launch file of ``[PACKAGE] FILE``; ``ValueError`` with the reason if none."""
    if len(words) == 1:
        path = Path(words[0])
        if not path.is_file():
            raise ValueError(f"no launch file {path}")
        return path
    if len(words) != 2:
        raise ValueError(USAGE)
    from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
    package, name = words
    try:
        share = Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise ValueError(f"package {package} not found in AMENT_PREFIX_PATH (source the "
                         "workspace's install/setup.bash)") from None
    found = sorted(p for p in share.rglob(name) if p.is_file())
    if not found:
        raise ValueError(f"no launch file {name} in {share}")
    return found[0]


def main(argv: list[str] | None = None) -> int:
    """Run a launch file as ``ros2 launch`` does; return the exit code."""
    argv = sys.argv[1:] if argv is None else argv
    show = "--show-args" in argv
    words = [w for w in argv if w != "--show-args"]
    positional = [w for w in words if ":=" not in w]
    arguments = [w for w in words if ":=" in w]
    if not positional or words[:len(positional)] != positional:
        return _fail(f"launch arguments come after the file; {USAGE}")
    try:
        from launch import LaunchDescription, LaunchService
        from launch.actions import IncludeLaunchDescription
        from launch.launch_description_sources import PythonLaunchDescriptionSource
    except ImportError as exc:
        return _fail(f"the ROS 2 launch system is not installed ({exc}); see docs/install.md")
    try:
        path = _launch_file(positional)
    except ValueError as exc:
        return _fail(str(exc))
    source = PythonLaunchDescriptionSource(str(path.resolve()))
    if show:
        for argument in source.try_get_launch_description_without_context() \
                .get_launch_arguments():
            print(f"    '{argument.name}':\n        {argument.description}")
        return 0
    service = LaunchService(argv=arguments)
    service.include_launch_description(LaunchDescription([IncludeLaunchDescription(
        source, launch_arguments=[tuple(a.split(":=", 1)) for a in arguments])]))
    return service.run()


if __name__ == "__main__":
    sys.exit(main())
