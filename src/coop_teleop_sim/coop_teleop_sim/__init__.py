"""PyBullet plant, grasp/object contact model and plant node; hardware bridge."""
