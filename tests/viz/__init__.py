"""Looking at runs: MCAP, the live view, the animation, the HTML report."""
