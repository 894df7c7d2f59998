"""Emulators of the real devices that speak their documented protocols, for tests and dry runs."""
