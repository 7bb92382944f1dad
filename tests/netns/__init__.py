"""Deployments across real network stacks: Linux network namespaces joined by veth pairs
and a bridge (root only; skipped elsewhere), and the plain zenoh barrier they are measured against."""
