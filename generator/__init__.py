"""The keyframe description generator (torch): model, training, sampling, datasets and metrics."""
