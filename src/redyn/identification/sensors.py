"""Sensor defaults, in one place: the synthetic rig's sensors and the velocity filter's prior.

The two sets differ on purpose. ``RIG_*`` are the sensors of redyn's synthetic rig
(``synth.synthesize``, ``redyn synth``): what a measured run is recorded with, and what its
file's metadata then states. ``FILTER_*`` are what the Kalman filter and RTS smoother
(``estimate``) assume when told nothing about the sensor: a generic 1 mm analogue position
sensor, the noise the filter's default white-jerk density was tuned for. Callers that know
the sensor (``validate``, ``identify`` reading a file's metadata) pass its values instead.
"""

from __future__ import annotations

#: The synthetic rig: position noise (standard deviation) [m].
RIG_POSITION_NOISE = 0.5e-3

#: The synthetic rig: position quantization step [m].
RIG_QUANTIZATION = 0.1e-3

#: The synthetic rig: chamber pressure noise (standard deviation) [Pa].
RIG_PRESSURE_NOISE = 0.05e6

#: The velocity estimators' prior for an unknown sensor: position noise [m].
FILTER_POSITION_NOISE = 1e-3

#: The velocity estimators' prior for an unknown sensor: quantization step [m] (analogue).
FILTER_QUANTIZATION = 0.0

#: Smallest noise levels a fit or an estimator is weighted with [m], [Pa]: a noise of 0
#: (a noise-free synthetic record) would divide by zero.
MIN_POSITION_NOISE = 1e-6
MIN_PRESSURE_NOISE = 1e3
