"""Skills (above the HAL, below the planners): tickable state machines over the HAL Protocols, shared by
the behaviours, the collection and ``gws-sim`` (the grasp interaction, the release, the probe line), and
the Protocols of the decisions the tree delegates."""
