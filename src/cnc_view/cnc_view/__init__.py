"""Live view of the contouring graph in Foxglove."""
