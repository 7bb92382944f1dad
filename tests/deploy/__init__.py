"""The parts of a deployment, each alone: no zenoh session, no processes."""
