"""activity-snippets, the ground every package stands on: the data model (keyframe descriptions, snippets,
poses), file formats and their schemas, the root errors, the pose-state layout, text and progress formatting,
and the locator of shipped resources. It imports nothing else of the project."""

__version__ = "0.1.0"
