"""The training budget every binary defaults to (agents.train, agents.sweep,
agents.benchmark): the paper's, where the paper states it (Sec.
"Experiment Setup")."""

TOTAL_STEPS = 1_000_000  # environment steps per run (paper: 1e6).
EVAL_EVERY = 10_000  # steps between evaluations (paper: every 1e4).
EVAL_EPISODES = 10  # deterministic episodes per evaluation (ours).
CHECKPOINT_EVERY = 50_000  # steps between checkpoints (ours).
