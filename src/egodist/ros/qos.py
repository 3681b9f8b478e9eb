"""The ROS 2 QoS profiles egodist uses, as Cyclone DDS ``Qos`` objects (rmw/qos_profiles.h)."""

from __future__ import annotations

from typing import Any


def _reliable(depth: int, transient_local: bool = False) -> Any:
    """Reliable (writers block at most 100 ms), keep last ``depth``, volatile or transient local."""
    from cyclonedds.core import Policy
    from cyclonedds.qos import Qos
    from cyclonedds.util import duration

    return Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
               Policy.History.KeepLast(depth),
               Policy.Durability.TransientLocal if transient_local else Policy.Durability.Volatile)


def default_qos() -> Any:
    """``rmw_qos_profile_default``: reliable, keep last 10, volatile."""
    return _reliable(10)


def sensor_data_qos() -> Any:
    """``rmw_qos_profile_sensor_data``: best effort, keep last 5, volatile."""
    from cyclonedds.core import Policy
    from cyclonedds.qos import Qos

    return Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5), Policy.Durability.Volatile)


def tf_qos() -> Any:
    """tf2_ros's ``DynamicListenerQoS`` for ``/tf``: reliable, keep last 100, volatile."""
    return _reliable(100)


def tf_static_qos() -> Any:
    """tf2_ros's ``StaticListenerQoS`` for ``/tf_static``: reliable, keep last 100, transient local (a
    static broadcaster publishes once; a late reader still gets it)."""
    return _reliable(100, transient_local=True)
