"""Parameters of running nodes: list, get and set through their parameter services."""
