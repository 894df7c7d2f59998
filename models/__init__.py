"""torch models: haptic auto-encoder, stability net, re-grasp policy."""
