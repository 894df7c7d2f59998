"""Command-line tools, configuration and wiring of devices to the tree."""
