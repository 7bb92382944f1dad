"""The SimPy kernel: the simulation, agents' processes, the recorder, summary, runtime faults, the direct reference integration."""
