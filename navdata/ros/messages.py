"""Build ROS messages and write bags with `rosbags` (the exporter and the tests use it).

`BagWriter` writes one bag of any storage (``ros1``: a ``.bag`` file; ``sqlite3`` or
``mcap``: a ROS 2 bag directory) from messages built by `BagWriter.msg`, which fills
every field the caller leaves out with its zero value (so a message needs only the
fields that matter).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from navdata.dataset._optional import require

STORAGES = ("ros1", "sqlite3", "mcap")


def quaternion(yaw: float) -> dict[str, float]:
    """A rotation about z by `yaw` [rad] as quaternion fields."""
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


class BagWriter:
    """Write messages into a new bag (a context manager)."""

    def __init__(self, path: str | Path, storage: str = "mcap") -> None:
        require("rosbags", "writing bags", "ros")
        from rosbags.typesys import Stores, get_typestore

        if storage not in STORAGES:
            raise ValueError(f"bag storage must be one of {', '.join(STORAGES)}, got {storage!r}")
        self.path, self.storage = Path(path), storage
        self.store = get_typestore(Stores.ROS1_NOETIC if storage == "ros1"
                                   else Stores.ROS2_HUMBLE)
        self._conns: dict[str, Any] = {}
        if storage == "ros1":  # rosbags' ROS 1 store lacks tf2_msgs: ROS 2's is the same
            ros2 = get_typestore(Stores.ROS2_HUMBLE)
            self.store.register({"tf2_msgs/msg/TFMessage":
                                 ros2.fielddefs["tf2_msgs/msg/TFMessage"]})
            from rosbags.rosbag1 import Writer as Writer1

            self._w: Any = Writer1(self.path)
        else:
            from rosbags.rosbag2 import StoragePlugin
            from rosbags.rosbag2 import Writer as Writer2

            plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
            self._w = Writer2(self.path, version=9, storage_plugin=plugin)

    def __enter__(self) -> BagWriter:
        self._w.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self._w.close()

    def msg(self, typename: str, **fields: Any) -> Any:
        """A message of `typename` (``pkg/msg/Name``); nested fields may be given as dicts."""
        from rosbags.typesys.store import Nodetype

        cls = self.store.types[typename]
        _, defs = self.store.fielddefs[typename]
        kw = {}
        for name, (kind, desc) in defs:
            given = fields.pop(name, None)
            if kind == Nodetype.NAME:
                kw[name] = (given if given is not None and not isinstance(given, dict)
                            else self.msg(desc, **(given or {})))
            elif given is not None:
                kw[name] = given
            else:
                kw[name] = self._zero(kind, desc)
        if fields:
            raise ValueError(f"{typename} has no fields {sorted(fields)}")
        return cls(**kw)

    def _zero(self, kind: Any, desc: Any) -> Any:
        from rosbags.typesys.store import Nodetype

        if kind == Nodetype.BASE:
            t = desc[0]
            return "" if t == "string" else False if t == "bool" else (
                0.0 if t.startswith("float") else 0)
        (ekind, edesc), n = desc
        if ekind == Nodetype.BASE:
            dtype = {"bool": np.bool_, "byte": np.uint8, "char": np.uint8}.get(edesc[0],
                                                                           edesc[0])
            if edesc[0] == "string":
                return [""] * n if kind == Nodetype.ARRAY else []
            return np.zeros(n if kind == Nodetype.ARRAY else 0, dtype=dtype)
        return [self.msg(edesc) for _ in range(n)] if kind == Nodetype.ARRAY else []

    def header(self, t_ns: int, frame_id: str) -> dict[str, Any]:
        stamp = {"sec": int(t_ns // 1_000_000_000), "nanosec": int(t_ns % 1_000_000_000)}
        return {"stamp": stamp, "frame_id": frame_id}

    def write(self, topic: str, typename: str, t_ns: int, message: Any) -> None:
        """Write `message` on `topic` at recording time t_ns [ns]."""
        conn = self._conns.get(topic)
        if conn is None:
            conn = self._conns[topic] = self._w.add_connection(topic, typename,
                                                               typestore=self.store)
        if self.storage == "ros1":
            data = self.store.serialize_ros1(message, typename)
        else:
            data = self.store.serialize_cdr(message, typename)
        self._w.write(conn, int(t_ns), data)
