"""Visual features: value s and interaction matrix L of image primitives (eq. 3, 13-15)."""

from .circle import circle_ellipse, circle_feature
from .cylinder import cylinder_feature, cylinder_limbs
from .ellipse import Ellipse, ellipse_feature
from .feature import Feature, stack_features
from .line import line_feature, wrap_angle
from .point import point_feature, point_interaction, points_feature, points_value
from .sphere import sphere_ellipse, sphere_feature, sphere_value

__all__ = [
    "Ellipse", "Feature", "circle_ellipse", "circle_feature", "cylinder_feature",
    "cylinder_limbs", "ellipse_feature", "line_feature", "point_feature",
    "point_interaction", "points_feature", "points_value", "sphere_ellipse", "sphere_feature", "sphere_value",
    "stack_features", "wrap_angle",
]
