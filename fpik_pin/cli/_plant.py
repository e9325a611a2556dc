"""The sensor options ``fpik track`` and ``fpik solve`` share: a plug-in plant and its frames.

``--plant module:Class`` (or ``file.py:Class``) with ``--plant-args JSON`` replaces the model
plant (``--exact`` / ``--perturb-seed`` / noise); ``--base-frame`` and ``--marker`` register
its readings (see :mod:`fpik_pin.sensors`), and ``--targets-frame sensor`` maps target files by
the same transform.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from fpik_pin.cli._options import Models, float_list, make_plant
from fpik_pin.exceptions import ParameterError
from fpik_pin.sensors import POSITION_ONLY_F, RegisteredPlant, Registration, load_plant

TARGET_FRAMES = ("base", "sensor")


def add_plant_options(p: argparse.ArgumentParser) -> None:
    """``--plant``, ``--plant-args``, ``--base-frame``, ``--marker``, ``--targets-frame``."""
    g = p.add_argument_group(
        "a real sensor (instead of --exact / --perturb-seed / noise; see docs/real-arm.md)"
    )
    g.add_argument(
        "--plant",
        metavar="MODULE:CLASS",
        help="a plug-in plant: any class with nq and measure(q) -> pose12 (12 values) or a "
        "position (3 values), from an importable module or a file.py",
    )
    g.add_argument(
        "--plant-args",
        metavar="JSON",
        help='the plug-in\'s keyword arguments as a JSON object, e.g. \'{"host": "10.0.0.2"}\'',
    )
    g.add_argument(
        "--base-frame",
        type=float_list,
        metavar="X,Y,Z[,QX,QY,QZ,QW]",
        help="the robot base's pose in the sensor's frame [m] (default identity)",
    )
    g.add_argument(
        "--marker",
        type=float_list,
        metavar="X,Y,Z[,QX,QY,QZ,QW]",
        help="the marker's pose in the end-effector frame [m] (default identity)",
    )
    g.add_argument(
        "--targets-frame",
        choices=TARGET_FRAMES,
        default="base",
        help="a target file holds tool poses in the base frame (default) or marker poses in "
        "the sensor's frame (mapped like the readings)",
    )


def registration(args: argparse.Namespace) -> Registration | None:
    """The frames given, or None."""
    base, marker = getattr(args, "base_frame", None), getattr(args, "marker", None)
    if base is None and marker is None:
        return None
    for flag, value in (("--base-frame", base), ("--marker", marker)):
        if value is not None and len(value) not in (3, 7):
            raise ParameterError(
                f"{flag} needs 3 values (x,y,z [m]) or 7 (x,y,z,qx,qy,qz,qw), got {len(value)}"
            )
    return Registration(base, marker)


def sensor_plant(args: argparse.Namespace, models: Models) -> Any:
    """The plant: the plug-in (registered) when ``--plant`` is given, else the model plant.

    With a plug-in, ``models`` is marked ``exact_kind = "plant"`` and a position-only plug-in
    (``position_only = True``) gets a position-only task F unless ``--F`` is given.

    Raises:
        FpikError: Bad option combinations, JSON, or plug-in.
    """
    reg = registration(args)
    if args.plant is None:
        if args.plant_args is not None:
            raise ParameterError("--plant-args needs --plant")
        if reg is not None or args.targets_frame != "base":
            raise ParameterError(
                "--base-frame, --marker and --targets-frame apply to the readings of a --plant"
            )
        return make_plant(args, models.exact)
    clash = [
        flag
        for flag, given in (
            ("--exact", args.exact is not None),
            ("--perturb-seed", args.perturb_seed is not None),
            ("--noise-position", args.noise_position > 0),
            ("--noise-rotation", args.noise_rotation > 0),
            ("--noise-seed", args.noise_seed is not None),
        )
        if given
    ]
    if clash:
        raise ParameterError(f"--plant replaces {', '.join(clash)}: give one or the other")
    kwargs: dict[str, Any] = {}
    if args.plant_args is not None:
        try:
            kwargs = json.loads(args.plant_args)
        except json.JSONDecodeError as exc:
            raise ParameterError(f"--plant-args is not JSON: {exc}") from None
        if not isinstance(kwargs, dict):
            raise ParameterError(f"--plant-args must be a JSON object, got {args.plant_args!r}")
    plant = RegisteredPlant(load_plant(args.plant, kwargs), reg)
    if plant.nq != models.nominal.nq:
        raise ParameterError(
            f"plant {args.plant} has nq = {plant.nq}; {models.nominal.name} has "
            f"{models.nominal.nq} joints"
        )
    models.exact_kind = "plant"
    if plant.position_only and getattr(args, "solver_F", None) is None:
        args.solver_F = list(POSITION_ONLY_F)
    return plant


def targets_to_robot(args: argparse.Namespace, poses: np.ndarray) -> np.ndarray:
    """Target poses of a file in the robot's base frame (``--targets-frame``)."""
    if args.targets_frame == "base":
        return poses
    reg = registration(args)
    if reg is None:
        raise ParameterError("--targets-frame sensor needs --base-frame and/or --marker")
    return reg.to_robot(poses)


__all__ = ["TARGET_FRAMES", "add_plant_options", "registration", "sensor_plant", "targets_to_robot"]
