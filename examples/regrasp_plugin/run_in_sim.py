"""Runs the ``nudge`` re-grasp policy of this plugin in simulation: one episode, every grasp re-grasped.

    pip install -e examples/regrasp_plugin     # once: the entry point is how gws finds the policy
    python examples/regrasp_plugin/run_in_sim.py

``policy.p_threshold: 1.0`` makes the stability estimator judge every grasp unstable, so the loop asks
the policy for an adjustment until T_max grasps (here 3) have been made and then lifts the last.
"""

from __future__ import annotations

import sys

import gws


def main() -> int:
    try:
        cfg = gws.load_config(overrides=["policy.regrasp={type: nudge, turn: 0.3}", "policy.p_threshold=1.0",
                                         "policy.max_trials=3", "scan.n_scans=3", "scan.max_scans=4",
                                         "localization.n_particles=1000"])
    except gws.ConfigError as e:
        print(f"{e}\n(is the plugin installed? pip install -e examples/regrasp_plugin)", file=sys.stderr)
        return 2
    print(f"policy.regrasp: {cfg.policy.regrasp}")

    def on_trial(trial: gws.Trial) -> None:
        adjust = trial.trace.get("adjustment")
        how = "initial grasp" if adjust is None else "nudged by (" + ", ".join(f"{v:+.3f}" for v in adjust) + ")"
        print(f"trial {trial.index}: {how}, p = {trial.trace.get('p', float('nan')):.2f}, "
              f"{trial.trace.get('decision')}")

    result = gws.run_episodes(cfg, 1, seed=0, on_trial=on_trial)
    s = result.summaries[0]
    print(f"episode 0: {s.object}: {s.outcome} after {s.trials} grasps")
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main())
