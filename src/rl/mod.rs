//! Reinforcement learning: MLPs, Adam, PPO, reference environments (DESIGN.md §7).
