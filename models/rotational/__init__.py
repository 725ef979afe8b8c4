"""Rotational mechanics with Modelica Standard Library semantics, and a hybrid chain solver.

Components (equations in each docstring; sign conventions in :mod:`models.rotational.components`):
:class:`Inertia`, :class:`Fixed`, :class:`IdealGear`, :class:`SpringDamper`, :class:`ElastoBacklash`,
:class:`Clutch` (stuck / sliding / free), torque sources (:class:`Torque` with any :class:`Signal`,
:func:`ConstantTorque`, :func:`RampTorque`, :func:`TableTorque`, :class:`SpeedDependentTorque`,
:func:`QuadraticSpeedDependentTorque`) and signals (:class:`Constant`, :class:`Step`, :class:`Ramp`,
:class:`TimeTable`, :class:`Function`).

:class:`Model` assembles any set of them; ``Model(...).simulate(t_end)`` returns a :class:`Result`
with every body's ``w``/``phi``/``a``/``jerk`` and every part's ``tau``, ``w_rel``, ``mode`` and energy.
"""

from models.rotational.components import (
    BACKLASH_EPS,
    Brake,
    Clutch,
    Constant,
    ConstantTorque,
    Differential,
    ElastoBacklash,
    Fixed,
    Function,
    IdealGear,
    Inertia,
    QuadraticSpeedDependentTorque,
    Ramp,
    RampTorque,
    Signal,
    Sine,
    SpeedDependentTorque,
    SpringDamper,
    Step,
    TableTorque,
    TimeTable,
    Torque,
)
from models.rotational.solver import BACKWARD, FORWARD, FREE, STUCK, Model, ModelError, Result, mode_name

__all__ = [
    "BACKLASH_EPS", "Brake", "Clutch", "Constant", "ConstantTorque", "Differential", "ElastoBacklash", "Fixed", "Function",
    "IdealGear", "Inertia", "QuadraticSpeedDependentTorque", "Ramp", "RampTorque", "Signal", "Sine",
    "SpeedDependentTorque", "SpringDamper", "Step", "TableTorque", "TimeTable", "Torque",
    "BACKWARD", "FORWARD", "FREE", "STUCK", "Model", "ModelError", "Result", "mode_name",
]
