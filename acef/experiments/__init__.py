"""The paper's experiments, run with simulated operators (one module per experiment)."""

DEFAULT_TRIALS = 10  # paired trials per condition, `acef experiment NAME` without --trials
PAPER_TRIALS = 20  # per condition, `acef experiment NAME --paper`
