"""The robot description (the second-lowest layer): plain numbers and URDF text for the 3F hand
and the Fetch arm. No simulator, no device: every layer above may read it."""
