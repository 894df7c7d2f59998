"""The Fetch arm through rosbridge (roslibpy): joint trajectories, joint states."""
