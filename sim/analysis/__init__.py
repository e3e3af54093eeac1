"""What a run means: metrics (grip force against the item's bounds, grasp quality, slip), the
run's figure and its animation."""

__all__ = ["metrics", "plots", "animate"]
