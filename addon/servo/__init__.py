"""Eye Servo's visual-servo core: numpy only, arrays in and arrays out (eq. 1-15).

* ``camera``: the frame convention (x right, y down, z forward) and image coordinates;
* ``features``: value s and interaction matrix L of points, lines, spheres, circles,
  cylinders (eq. 3, 13-15);
* ``tasks``: X-to-Y tasks, their stacking and the combination matrix (section 4.1, eq. 6);
* ``kinematics``: the chain Jacobian J(q) and H = L J (eq. 4-5);
* ``split``: the task split once a step: rank, combination matrix, filtered inverse, null-space projector (eq. 1, 6);
* ``law``: the control law with joint-limit avoidance (eq. 1, 2, 9-11), one general step for every task;
* ``limits``: joint limits, gradient (eq. 7-8) and redundancy (eq. 9-12) schemes;
* ``saturation``: the final guarantee that no joint ever crosses a limit;
* ``feedforward``: the moving-target term.
"""

from .camera import BLENDER_TO_CAMERA, Intrinsics, project
from .errors import ServoError
from .feedforward import TargetMotion
from .kinematics import camera_jacobian, task_jacobian
from .law import MAX_GAIN_STEP, METHODS, ServoSettings, StepResult, effective_gain, servo_step
from .limits import JointLimits, joint_limit_cost
from .tasks import (
    Task, circle_to_ellipse, combination_matrix, cylinder_to_lines, line_to_line,
    point_to_line, point_to_point, polygon_to_polygon, sphere_to_circle, sphere_to_point,
    stack_tasks,
)

__all__ = [
    "BLENDER_TO_CAMERA", "Intrinsics", "JointLimits", "MAX_GAIN_STEP", "METHODS", "ServoError",
    "ServoSettings", "StepResult", "TargetMotion", "Task", "camera_jacobian",
    "circle_to_ellipse", "combination_matrix", "cylinder_to_lines", "effective_gain", "joint_limit_cost",
    "line_to_line", "point_to_line", "point_to_point", "polygon_to_polygon", "project",
    "servo_step", "sphere_to_circle", "sphere_to_point", "stack_tasks", "task_jacobian",
]
