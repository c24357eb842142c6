"""JAiLeR: joint-space reaching control learned with PPO (Kumar et al.), reimplemented on pybullet."""
