"""control layer: harmonic controllers, their paths and domains, movement patterns, robots.

* :mod:`~varauto.control.harmonic`: one harmonic field per via point from one sparse
  factorisation (goal 1, blocked 0), cached on disk;
* :mod:`~varauto.control.paths`: continuous gradient ascent with a discrete fallback that
  always reaches the goal; :mod:`~varauto.control.geometry`: exact segment checks;
* :mod:`~varauto.control.domains`: from which via points each controller is applicable;
* :mod:`~varauto.control.patterns`: straight, harmonic and two-segment movement;
* :mod:`~varauto.control.robots` and :mod:`~varauto.control.follow`: pure kinematics and
  continuous-time path following. See ``docs/control.md``.
"""

from __future__ import annotations

from varauto.control.domains import DomainSettings, controller_paths
from varauto.control.follow import Trajectory, follow_path
from varauto.control.geometry import polyline_free, segment_free
from varauto.control.harmonic import HarmonicSolver, controller_fields, paper_convention_field
from varauto.control.paths import Path, ascent_direction, descend
from varauto.control.patterns import Pattern, pattern_path, straight_path, two_segment_path
from varauto.control.robots import (
    LeggedRobot,
    Pose,
    Robot,
    Velocity,
    WheeledRobot,
    fit_robot,
    for_robot,
    joystick_step,
    robot_named,
    step,
)

__all__ = [
    "DomainSettings",
    "HarmonicSolver",
    "LeggedRobot",
    "Path",
    "Pattern",
    "Pose",
    "Robot",
    "Trajectory",
    "Velocity",
    "WheeledRobot",
    "ascent_direction",
    "controller_fields",
    "controller_paths",
    "descend",
    "fit_robot",
    "follow_path",
    "for_robot",
    "joystick_step",
    "paper_convention_field",
    "pattern_path",
    "polyline_free",
    "robot_named",
    "segment_free",
    "step",
    "straight_path",
    "two_segment_path",
]
