"""The graph contract of the CNC stack: what every node and tool stands on."""
