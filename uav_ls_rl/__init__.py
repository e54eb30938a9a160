# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""UAV base station trajectories with landing spots, learned by a Q-network.

The core (everything in this package except ``uav_ls_rl.nodes``) imports no ROS; the
command line loads none either (``uav-ls-rl demo`` imports the process harness,
``uav_ls_rl.nodes.harness``, only when it runs). ``test/test_core_no_ros.py`` checks both.
"""


def _version() -> str:
    """The version of package.xml, as the installed distribution records it.

    A source tree that was never installed reads package.xml itself.
    """
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("uav_ls_rl")
    except PackageNotFoundError:
        import xml.etree.ElementTree as ElementTree
        from pathlib import Path
        package_xml = Path(__file__).resolve().parent.parent / "package.xml"
        return ElementTree.parse(package_xml).findtext("version").strip()


__version__ = _version()
