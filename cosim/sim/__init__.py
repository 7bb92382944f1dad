"""The SimPy kernel: the simulation, agents' processes, the recorder, summary and its measures (metrics), the direct reference integration."""
