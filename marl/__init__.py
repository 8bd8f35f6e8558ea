"""marl: multi-agent RL environments for cable-driven parallel robots."""
