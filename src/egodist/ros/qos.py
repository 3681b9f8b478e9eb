"""The ROS 2 QoS profiles egodist uses, as Cyclone DDS ``Qos`` objects (rmw/qos_profiles.h)."""

from __future__ import annotations

from typing import Any


def default_qos() -> Any:
    """``rmw_qos_profile_default``: reliable, keep last 10, volatile."""
    from cyclonedds.core import Policy
    from cyclonedds.qos import Qos
    from cyclonedds.util import duration

    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
        Policy.History.KeepLast(10),
        Policy.Durability.Volatile,
    )


def sensor_data_qos() -> Any:
    """``rmw_qos_profile_sensor_data``: best effort, keep last 5, volatile."""
    from cyclonedds.core import Policy
    from cyclonedds.qos import Qos

    return Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5), Policy.Durability.Volatile)


def tf_qos() -> Any:
    """tf2_ros's ``DynamicListenerQoS`` for ``/tf``: reliable, keep last 100, volatile."""
    from cyclonedds.core import Policy
    from cyclonedds.qos import Qos
    from cyclonedds.util import duration

    return Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
               Policy.History.KeepLast(100), Policy.Durability.Volatile)


def tf_static_qos() -> Any:
    """tf2_ros's ``StaticListenerQoS`` for ``/tf_static``: reliable, keep last 100, transient local (a
    static broadcaster publishes once; a late reader still gets it)."""
    from cyclonedds.core import Policy
    from cyclonedds.qos import Qos
    from cyclonedds.util import duration

    return Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
               Policy.History.KeepLast(100), Policy.Durability.TransientLocal)
