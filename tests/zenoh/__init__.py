"""The zenoh transport, the wire format and deployments."""
