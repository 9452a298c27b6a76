"""axlebox.sim: a vehicle-track simulator that writes realistic MCAP ride logs with ground truth.

The model is the paper's 7-body wagon (car body, 2 wheelsets, 4 axle boxes; optionally on a
Y25-like primary suspension with Lenoir friction and two-stage coils) with nonlinear
Hertz contact on a moving-mass track, Kalker creep lateral dynamics, standard track PSDs, and a
sensor chain at 150 Hz (anti-aliased, optionally miscalibrated, noisy, with drops and stamp
jitter).
"""

from axlebox.sim.fleet import fleet_rides, fleet_specs, simulate_fleet
from axlebox.sim.mcap_out import ENCODINGS, write_ride
from axlebox.sim.ride import WHEELS, RideSpec, SimulatedRide, Topic, simulate_ride
from axlebox.sim.sensors import SensorErrors, SensorOptions, draw_sensor_errors
from axlebox.sim.track import (
    TRACK_CLASSES,
    TrackProfile,
    band_rms,
    route_id_of,
    synthesise_track,
)
from axlebox.vehicle import (
    BUILTIN_VEHICLES,
    Vehicle,
    builtin_vehicle,
    default_vehicle_toml,
    load_vehicle,
)

__all__ = [
    "BUILTIN_VEHICLES",
    "ENCODINGS",
    "TRACK_CLASSES",
    "WHEELS",
    "RideSpec",
    "SensorErrors",
    "SensorOptions",
    "SimulatedRide",
    "Topic",
    "TrackProfile",
    "Vehicle",
    "band_rms",
    "builtin_vehicle",
    "default_vehicle_toml",
    "draw_sensor_errors",
    "fleet_rides",
    "fleet_specs",
    "load_vehicle",
    "route_id_of",
    "simulate_fleet",
    "simulate_ride",
    "synthesise_track",
    "write_ride",
]
