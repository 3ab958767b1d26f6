"""The visual servo controller: image features, the QP (tasks, limits, back ends), the IBVS baseline,
the closed-loop simulation and the servo log file.

This package imports nothing of the application (:mod:`servo.teleop`, :mod:`servo.experiments`, the
command line): it is the library part of :mod:`servo`.
"""
