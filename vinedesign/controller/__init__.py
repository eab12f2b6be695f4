"""The controller: configuration export, the link to the firmware, push, and the simulator.

The firmware itself (MicroPython) lives in the repository's ``controller/`` folder.
"""
