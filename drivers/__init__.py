"""Servo-side code: Dynamixel adapters over dynamixel-sdk and the byte-level simulated bus.

This package knows ticks, registers and bytes and never imports ``robokin``'s kinematics; it reads only
the arm config's servo and bus specs. The adapters and the simulator arrive with their own issue.
"""
