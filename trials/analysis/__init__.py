"""Analysis of trials and paths: pursuit laws, pairs, figures, the sim-to-real gap."""
