"""Perception: the camera model, detectors, rendering, the gyro and the bearing filter.

Everything here turns images and inertial readings into what the laws may see (the
body-frame bearing of the obstacle and its apparent angular size); nothing here sees the
obstacle's range. OpenCV is imported only by the functions that need it.
"""
