"""Know your robot: the robot log format, parameter identification from logs, excitation
experiments, and a feasibility datasheet (``twip identify``, ``twip assess``, ``twip motor``)."""
