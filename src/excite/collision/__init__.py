"""Collision checking: the environment (floor, boxes, clearance) and the signed distances of an
arm's collision bodies to each other and to it, with exact gradients."""

from excite.collision.distance import (
    Clearance,
    CollisionModel,
    check_start,
    collision_model,
    min_clearance,
)
from excite.collision.environment import Box, Environment, load_environment

__all__ = [
    "Box",
    "Clearance",
    "CollisionModel",
    "Environment",
    "check_start",
    "collision_model",
    "load_environment",
    "min_clearance",
]
