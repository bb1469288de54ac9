"""Zenoh key expressions of ROS topics and services, and DDS type names (rmw_zenoh Jazzy).

Data key expression (design doc, "Topic and Service name mapping"):
``<domain_id>/<fully qualified name without leading '/'>/<DDS type name>/<RIHS01 hash>``,
e.g. ``0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c74...``. Inner slashes of the
name stay (only the leading/trailing one is stripped, as ``strip_slashes`` does).
"""

from __future__ import annotations

__all__ = ["dds_type_name", "ros_type_name", "strip_slashes", "topic_keyexpr"]


def strip_slashes(name: str) -> str:
    """Drop one leading and one trailing ``/`` (rmw_zenoh's ``strip_slashes``)."""
    start = 1 if name.startswith("/") else 0
    end = len(name) - 1 if name.endswith("/") and len(name) > start else len(name)
    return name[start:end]


def topic_keyexpr(domain_id: int, fully_qualified_name: str, dds_type: str,
                  type_hash: str) -> str:
    """The key expression samples or queries of this topic/service are put on."""
    return f"{int(domain_id)}/{strip_slashes(fully_qualified_name)}/{dds_type}/{type_hash}"


def dds_type_name(ros_type: str) -> str:
    """``std_msgs/msg/String`` -> ``std_msgs::msg::dds_::String_`` (also ``srv`` types).

    rmw_zenoh builds it as ``<namespace>::dds_::<name>_`` (``type_support_common.cpp``);
    services use the request type's name with its ``Request_`` suffix removed.
    """
    parts = ros_type.split("/")
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"type name {ros_type!r} must look like 'pkg/msg/Name'")
    pkg, kind, name = parts
    return f"{pkg}::{kind}::dds_::{name}_"


def ros_type_name(dds_type: str) -> str:
    """Inverse of :func:`dds_type_name`; ValueError for anything else."""
    parts = dds_type.split("::")
    if len(parts) != 4 or parts[2] != "dds_" or not parts[3].endswith("_") or len(parts[3]) < 2:
        raise ValueError(f"{dds_type!r} is not a ROS 2 DDS type name")
    return f"{parts[0]}/{parts[1]}/{parts[3][:-1]}"
