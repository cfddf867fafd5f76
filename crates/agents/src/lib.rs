//! The multi-agent environment over the simulator: observations, rewards R1–R5, heterogeneous model assignment, termination, the `Policy` trait and baseline policies. Not built yet.
