//! The dfdx networks (D2MAV-A, MAASA), PPO with GAE and the joint loss, parallel rollouts and checkpoints. Not built yet.
