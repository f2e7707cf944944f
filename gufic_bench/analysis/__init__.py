"""Reading results: the terminal table and the paper's Table 1, figures and report.md, the
regression limits, the variance split and the claims' verdicts, time-step convergence."""
