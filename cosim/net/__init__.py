"""Moving beacons: the transport protocol, the in-process transport, the medium, zenoh sessions and transport, the wire format and its authentication."""
