"""The agent's model, free of SimPy: parameters, extremum seeking, formation control, neighbour rules, the beacon row and the compiled tick."""
