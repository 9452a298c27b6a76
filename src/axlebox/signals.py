"""Signal names: the one vocabulary every stage reads and writes.

A ride-table column is named ``[<role prefix>.]<place>.<quantity>[.<axis>][.std]``:

========================  ===================================================================
``axlebox_fl.acc.z``      measured: an accelerometer axis on the front-left axle box
``ws1_left.force.z``      measured (or derived from strain): the contact force, wheelset 1
``truth.ws1_left.irr.z``  ``truth.``: what the simulator knows (never on a measured ride)
``recon.ws1_left.irr.z``  ``recon.``: a reconstruction (the target without ``truth.``)
``recon.….std``           its standard deviation, from cross-validation
========================  ===================================================================

Places: the four axle boxes ``axlebox_{fl,fr,rl,rr}`` (front = wheelset 1, left/right in the
direction of travel), the wheels ``ws{1,2}_{left,right}``, the rails under wheelset 1
``rail_{left,right}``, the ``frame`` IMU and the ``vehicle``. Quantities: ``acc`` (m/s²),
``gyro`` (rad/s), ``force`` (N), ``irr`` (m, rail irregularity), ``strain`` / ``bend``
(strain bridges), ``speed`` (m/s).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "AXLEBOXES",
    "RECON_PREFIX",
    "SPEED",
    "STD_SUFFIX",
    "TRUTH_PREFIX",
    "SignalParts",
    "axlebox_of",
    "is_irregularity",
    "measured_name",
    "recon_name",
    "split_signal",
    "std_name",
    "truth_name",
]

#: The vehicle's speed over ground, m/s (the distance axis comes from it)
SPEED = "vehicle.speed"
TRUTH_PREFIX = "truth."
RECON_PREFIX = "recon."
STD_SUFFIX = ".std"
#: The axle boxes, front (wheelset 1) then rear, left then right
AXLEBOXES = ("axlebox_fl", "axlebox_fr", "axlebox_rl", "axlebox_rr")
#: The axle box above each wheel, and above each rail under wheelset 1
_BOX_OF_PLACE = {
    "ws1_left": "axlebox_fl",
    "ws1_right": "axlebox_fr",
    "ws2_left": "axlebox_rl",
    "ws2_right": "axlebox_rr",
    "rail_left": "axlebox_fl",
    "rail_right": "axlebox_fr",
}
_ROLES = {"recon": "reconstructed", "truth": "truth"}


def truth_name(name: str) -> str:
    """The simulator's true counterpart of a signal: ``ws1_left.force.z`` → ``truth.…``."""
    return name if name.startswith(TRUTH_PREFIX) else TRUTH_PREFIX + name


def measured_name(name: str) -> str:
    """A signal without its ``truth.`` prefix (what a measurement of it is called)."""
    return name.removeprefix(TRUTH_PREFIX)


def recon_name(target: str) -> str:
    """Column of a target's reconstruction: ``recon.`` + the signal without ``truth.``.

    A model trained on the simulator's true profile reconstructs the rail, not the truth:
    ``truth.ws1_left.irr.z`` → ``recon.ws1_left.irr.z``.
    """
    return RECON_PREFIX + measured_name(target)


def std_name(target: str) -> str:
    """Column of a reconstruction's standard deviation: ``recon.<signal>.std``."""
    return recon_name(target) + STD_SUFFIX


def is_irregularity(name: str) -> bool:
    """Rail geometry (``….irr.*``) rather than a force."""
    return ".irr." in name


def axlebox_of(name: str) -> str | None:
    """The axle box above a signal's place (``ws2_right.force.y`` → ``axlebox_rr``); None
    where the place has none (``frame``, ``vehicle``)."""
    place = measured_name(name).removeprefix(RECON_PREFIX).split(".", 1)[0]
    return place if place in AXLEBOXES else _BOX_OF_PLACE.get(place)


@dataclass(frozen=True)
class SignalParts:
    """A signal name taken apart: ``recon.ws1_left.force.z`` → role ``reconstructed``,
    place ``ws1_left``, quantity ``force``, axis ``z``."""

    role: str  # measured, truth or reconstructed
    place: str
    quantity: str
    axis: str
    std: bool = False


def split_signal(name: str) -> SignalParts:
    """Role, place, quantity and axis of a column name (the layout in the module docstring).

    Examples
    --------
    >>> split_signal("truth.ws1_left.irr.z")
    SignalParts(role='truth', place='ws1_left', quantity='irr', axis='z', std=False)
    >>> split_signal("vehicle.speed").axis
    ''
    """
    parts = name.split(".")
    std = len(parts) > 2 and parts[0] == "recon" and parts[-1] == "std"
    if std:
        parts = parts[:-1]
    role = "measured"
    if len(parts) > 1 and parts[0] in _ROLES:
        role, parts = _ROLES[parts[0]], parts[1:]
    quantity = parts[1] if len(parts) > 1 else ""
    return SignalParts(role, parts[0], quantity, ".".join(parts[2:]), std)
