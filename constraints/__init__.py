"""Constraint templates compiled from a spec and keyframe descriptions into vectorised cost closures."""
