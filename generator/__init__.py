"""The keyframe description generator: the model and its training (torch), sampling (numpy), datasets and metrics."""
