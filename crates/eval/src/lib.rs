//! Metrics and experiments over any `Policy`: scores, LOS events, convergence, intent accuracy, Wasserstein-1, the paper's tables and plots. Not built yet.
