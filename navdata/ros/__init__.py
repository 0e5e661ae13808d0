"""ROS bags in and out: real recordings as navdata datasets, dataset episodes as bags.

    >>> from navdata.ros import import_bags, export_bag
    >>> import_bags(["run1.bag", "run2_mcap/"], "out/real")      # navdata import-bag
    >>> export_bag("out/real", episode=0, out="ep0_bag")          # navdata export-bag

Pure Python through `rosbags` (the ``navdata[ros]`` extra; no ROS installation):
ROS 1 ``.bag``, ROS 2 sqlite3 (``.db3``) and mcap. Semantics: `navdata.ros.importer`,
`navdata.ros.scan` and docs/ros.md.
"""

from __future__ import annotations

from navdata.ros.bag import BagError, Topics
from navdata.ros.importer import ImportOptions, import_bags

__all__ = ["BagError", "ImportOptions", "Topics", "export_bag", "import_bags"]


def export_bag(*args, **kwargs):  # type: ignore[no-untyped-def]
    """`navdata.ros.exporter.export_bag` (imported lazily)."""
    from navdata.ros.exporter import export_bag as _export

    return _export(*args, **kwargs)
