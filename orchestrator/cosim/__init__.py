"""The co-simulation master: FMU I/O, the wheel interface, coupling schemes, the run description and loop, recording and results."""
