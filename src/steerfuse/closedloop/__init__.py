"""Closed loop: an exported model (or the expert) steers the simulated car; what happens.

Torch-free like the car's runner: numpy, onnxruntime, the simulator and matplotlib.
"""
