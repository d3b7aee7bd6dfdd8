"""Parameter sets: typed, unit-checked, loaded from the YAML files under config/."""
from .errors import ParameterError
from .schema import Bounds, iter_quantities, load_section, quantity
from .vehicle import (AxleTyreParams, BodyParams, RollKinematicsParams, RollParams, SteeringParams,
                      SuspensionParams, VehicleParams, load_vehicle)

__all__ = ["AxleTyreParams", "BodyParams", "Bounds", "ParameterError", "RollKinematicsParams",
           "RollParams", "SteeringParams", "SuspensionParams", "VehicleParams", "iter_quantities",
           "load_section", "load_vehicle", "quantity"]
