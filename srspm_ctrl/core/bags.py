"""ROS 2 bags read and written with ``rosbags`` (pure Python, no ROS installation), for one topic of one type.

A bag is a folder with ``metadata.yaml`` and its storage files (MCAP or SQLite); a storage file inside one
stands for its folder. Reading refuses, naming the bag and the topic (a :class:`~srspm_ctrl.errors.LogError`):
no such folder layout, a missing topic (the bag's topics listed), a topic of another message type, an
unreadable bag, no messages. Writing goes into a new folder and leaves nothing behind when it fails.
"""

import shutil
from pathlib import Path

from ..errors import LogError, OutputError, short

__all__ = ["bag_folder", "read_bag_messages", "write_bag_messages", "BAG_STORAGES", "message_types"]

BAG_STORAGES = ("mcap", "sqlite3")


def bag_folder(path):
    """The bag folder of a path (a storage file stands for the folder it is in)."""
    path = Path(path)
    if path.is_file() and (path.parent / "metadata.yaml").is_file():
        return path.parent
    return path


def read_bag_messages(path, topic, msgtype):
    """The deserialised messages of ``topic`` in a bag, in order (LogError as the module says).

    Parameters
    ----------
    path : str or Path
        The bag folder or one of its storage files.
    topic : str
    msgtype : str
        The message type the topic must carry, e.g. ``"sensor_msgs/msg/Imu"``.

    Returns
    -------
    folder : Path
    messages : list
    """
    from rosbags.highlevel import AnyReader

    folder = bag_folder(path)
    if not (folder / "metadata.yaml").is_file():
        raise LogError("not a ROS 2 bag: a bag is a folder with metadata.yaml and its storage files", file=path)
    messages = []
    try:
        with AnyReader([folder]) as reader:
            connections = [c for c in reader.connections if c.topic == topic]
            if not connections:
                topics = sorted({c.topic for c in reader.connections})
                raise LogError(f"no topic {topic!r} (the bag has {short(topics)}; --topic names it)", file=folder,
                               column=topic)
            wrong = [c.msgtype for c in connections if c.msgtype != msgtype]
            if wrong:
                raise LogError(f"topic {topic!r} carries {wrong[0]}, not {msgtype}", file=folder, column=topic)
            for connection, _, raw in reader.messages(connections=connections):
                messages.append(reader.deserialize(raw, connection.msgtype))
    except LogError:
        raise
    except Exception as exc:  # noqa: BLE001 - any reader failure is a bad bag
        raise LogError(f"not a readable ROS 2 bag ({type(exc).__name__}: {short(str(exc), 120)})", file=folder) from None
    if not messages:
        raise LogError(f"no messages on {topic!r}", file=folder, column=topic)
    return folder, messages


def message_types():
    """The ROS 2 Humble type store (``store.types["sensor_msgs/msg/Imu"]``, ...)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def write_bag_messages(out, topic, msgtype, messages, storage="mcap"):
    """Write ``(time [ns], message)`` pairs of one topic as a new bag folder ``out``.

    Parameters
    ----------
    out : str or Path
        Must not exist.
    topic, msgtype : str
    messages : iterable of (int, message)
        Messages of the type store's ``msgtype`` (:func:`message_types`).
    storage : {"mcap", "sqlite3"}

    Returns
    -------
    Path
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    out = Path(out)
    if storage not in BAG_STORAGES:
        raise LogError(f"unknown storage {storage!r}; known: {list(BAG_STORAGES)}")
    if out.exists():
        raise OutputError("exists already: a bag is written into a new folder", path=out)
    store = message_types()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    try:
        with Writer(out, version=9, storage_plugin=plugin) as writer:
            connection = writer.add_connection(topic, msgtype, typestore=store)
            for ns, msg in messages:
                writer.write(connection, ns, store.serialize_cdr(msg, msgtype))
    except BaseException as exc:
        shutil.rmtree(out, ignore_errors=True)  # never a half-written bag
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write the bag: {exc.strerror or exc}", path=out) from None
        raise
    return out
