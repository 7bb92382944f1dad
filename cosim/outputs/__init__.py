"""What runs write: atomic files, run folders, figures, measures, MCAP, live view, animation, HTML report."""
