"""The co-simulation master: steps the FroBot FMU with fmpy, moves messages, logs results."""
