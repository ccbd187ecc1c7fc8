"""A 2D LiDAR simulator: occupancy-grid worlds, a diff-drive robot, an LDS-01-like laser.

It records demonstration bags with a scripted driver and scores a policy in closed loop. This
package is for the desktop: the robot-side core (``aisra`` itself) never imports it.
"""
