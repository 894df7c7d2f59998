"""Hardware abstraction layer: device Protocols, readings, errors, lifecycle."""
