"""limen from Python: feel a teleoperated arm's joint limits.

The library's concepts with numpy arrays in and out. Positions are metres in the arm's
root frame (the device frame for the stylus), joint values radians.

>>> import limen
>>> arm = limen.Arm.youbot()
>>> cloud = arm.sample(0.005)           # the joint-limit boundary, w = 5 mm
>>> cloud.positions.shape[1], cloud.labels.dtype
(3, dtype('uint8'))

- ``Arm.youbot()``, ``Arm.from_file(path)``: an arm (docs/ARMS.md); ``forward`` and
  ``inverse`` take and give ``N x 3`` arrays.
- ``Arm.sample(spacing_m)``: the boundary as a ``Cloud`` (``positions``, ``angles``,
  ``labels``: read-only arrays sharing the cloud's memory; ``labels_table``; ``local(arm, command, radius_m)``, the paper's local
  retrieval; ``write(path)`` as PLY, PCD or CSV).
- ``WholeArm.from_file(path)``: an arm positioned by all its joints
  (``positioning = "all"``); ``forward``, ``tool_pose``, ``jacobian`` and
  ``within_limits`` over ``N x dof`` joint arrays. ``load_arm(path)`` loads either kind.
- ``WholeTeleoperator(arm, device="omni")``: the joint-space proxy's ``tick(hip)``.
- ``read_cloud(path)``: a file limen wrote, as a dict of arrays.
- ``Teleoperator(arm, cloud=None, renderer="cloud", device="omni")``: ``tick(hip)``.
- ``simulate(arm, path, cloud=None, renderer=None, device="omni")``: a stylus path
  through the tick, as the columns of ``limen simulate``'s CSV.
- ``native_tick_rate(arm, path, ...)``: the same tick loop run in Rust, ticks per second.

Errors are ``limen.Error`` and its subclasses ``InputError``, ``ArmError``,
``ParameterError`` and ``FileError``, with the library's messages.
"""

from ._limen import (
    Arm,
    ArmError,
    Cloud,
    Error,
    FileError,
    InputError,
    ParameterError,
    Teleoperator,
    WholeArm,
    WholeTeleoperator,
    load_arm,
    native_tick_rate,
    read_cloud,
    simulate,
)

__all__ = [
    "Arm",
    "ArmError",
    "Cloud",
    "Error",
    "FileError",
    "InputError",
    "ParameterError",
    "Teleoperator",
    "WholeArm",
    "WholeTeleoperator",
    "load_arm",
    "native_tick_rate",
    "read_cloud",
    "simulate",
]
