"""The ``map`` option of ``cotransport_v1``: a map name, a generated or ROS map, a file or a spec."""

from __future__ import annotations

from typing import Any

from envs.errors import ConfigError


def resolve_map(spec: Any) -> Any:
    """Loads a map option: a name, ``generated:SEED``, ``ros:...``, a YAML path, or a ``MapSpec``.

    ``ros:PATH[@X0,Y0,X1,Y1][@start=X,Y,YAW][@goal=X,Y,YAW]`` is a ROS map or a region of it
    (``envs.maps.region``); a ``MapSpec`` is returned as it is.
    """
    from envs.maps.io import load_map
    from envs.maps.region import is_ros_name, load_ros_region
    from envs.maps.spec import MapSpec

    if isinstance(spec, MapSpec):
        return spec
    if is_ros_name(spec):
        return load_ros_region(spec)
    if isinstance(spec, str) and spec.startswith("generated:"):
        from envs.maps.generate import generate_cluttered_map

        try:
            seed = int(spec.split(":", 1)[1])
        except ValueError as exc:
            raise ConfigError(f"map {spec!r}: expected 'generated:<integer seed>'") from exc
        return generate_cluttered_map(seed)
    return load_map(spec)
