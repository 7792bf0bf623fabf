"""Benchmarks (not tests): closed-loop sample rates against the ping-pong ceiling."""
