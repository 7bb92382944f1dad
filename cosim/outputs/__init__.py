"""What runs write: atomic files, run folders, figures, MCAP, live view, animation, HTML report (the measures are :mod:`cosim.sim.metrics`)."""
