"""Servo-side code: the bus contract (:mod:`drivers.contract`), the Dynamixel adapter over dynamixel-sdk
(:mod:`drivers.bus`), the Feetech adapter over the Feetech SDK (:mod:`drivers.feetech`), a bus chosen by vendor
(:mod:`drivers.buses`), one master per port (:mod:`drivers.port_lock`) and the byte-level simulated bus
(:mod:`drivers.sim`, which production code never imports).

This package knows ticks, registers and bytes and never imports ``robokin``; it reads only the arm config's
servo and bus specs.
"""
