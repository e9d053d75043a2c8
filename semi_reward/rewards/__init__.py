"""The intrinsic rewards: SEMI (the paper), its baselines (ICM, Disagreement, RND), and weighted sums of them."""
