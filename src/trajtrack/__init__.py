"""trajtrack: safe trajectory tracking for a differential-drive robot with CEC and GPI."""

from .errors import ConfigError
from .scenario import Obstacle, Scenario, Weights
from .simulate import SimResult, simulate

__version__ = "0.1.0"

__all__ = ["ConfigError", "Obstacle", "Scenario", "SimResult", "Weights", "simulate", "__version__"]
