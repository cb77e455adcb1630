"""Control-oriented use of the model: linearization, operating points, feedforward,
closed-loop simulation at controller rates, fast compiled calls, the model for MPC."""

from redyn.control.casadi_model import state_space_function
from redyn.control.closed_loop import Measured, simulate_closed_loop
from redyn.control.controllers import ModelBasedController, PIController
from redyn.control.fast import FastModel
from redyn.control.feedforward import FeedforwardResult, feedforward
from redyn.control.linearize import Linearization, Mode, linearize
from redyn.control.result import ClosedLoopResult
from redyn.control.trajectory import Trajectory, trajectory
from redyn.control.trim import OperatingPoint, trim

__all__ = ["ClosedLoopResult", "FastModel", "FeedforwardResult", "Linearization", "Measured", "Mode",
           "ModelBasedController", "OperatingPoint", "PIController", "Trajectory",
           "feedforward", "linearize", "state_space_function", "simulate_closed_loop", "trajectory", "trim"]
