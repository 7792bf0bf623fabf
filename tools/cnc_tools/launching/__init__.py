"""Starting the graph: workspace paths, scenario files, the launcher, composed execution, HAL."""
