"""tsfault: actuator fault estimation for nonlinear systems with Takagi–Sugeno fuzzy models."""

__version__ = "0.1.0"
