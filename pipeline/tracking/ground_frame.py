"""The ground (world / odometry) frame and the robot frame.

A robot pose (x, y, yaw) places the robot frame in the ground frame: x forward, y left, yaw
counter-clockwise (radians). A ground point p maps into the robot frame as

    p_r = R(-yaw) (p - t),   R(a) = [[cos a, -sin a], [sin a, cos a]]

so tracks kept in the ground frame do not spin when the robot turns.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Pose2D:
    """Robot pose in the ground frame: position (m) and yaw (rad, counter-clockwise)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def to_list(self) -> list[float]:
        return [round(float(self.x), 4), round(float(self.y), 4), round(float(self.yaw), 5)]


IDENTITY = Pose2D()


def world_to_robot(pose: Pose2D, x, y):
    """Ground-frame (x, y) -> robot-frame (x_r, y_r); arrays broadcast."""
    c, s = np.cos(pose.yaw), np.sin(pose.yaw)
    dx = np.asarray(x, dtype=float) - pose.x
    dy = np.asarray(y, dtype=float) - pose.y
    return c * dx + s * dy, -s * dx + c * dy


def robot_to_world(pose: Pose2D, xr, yr):
    """Robot-frame (x_r, y_r) -> ground-frame (x, y); the inverse of world_to_robot."""
    c, s = np.cos(pose.yaw), np.sin(pose.yaw)
    xr = np.asarray(xr, dtype=float)
    yr = np.asarray(yr, dtype=float)
    return pose.x + c * xr - s * yr, pose.y + s * xr + c * yr


def rotate_to_robot(pose: Pose2D, vx, vy):
    """A ground-frame vector expressed in the robot's axes (velocities)."""
    c, s = np.cos(pose.yaw), np.sin(pose.yaw)
    vx = np.asarray(vx, dtype=float)
    vy = np.asarray(vy, dtype=float)
    return c * vx + s * vy, -s * vx + c * vy
